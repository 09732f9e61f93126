"""The imp_cosim module's own checks: ports, settings, what a bad participant is told before it
joins, signals, values by name and run_scenario (these two with runs of the orchestrator binary).
The SDK examples' runs on the bus are tested end to end in tests/tests/e2e/sdk.rs."""

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

import numpy as np

import imp_cosim

SETTINGS = {
    "IMP_RUN_ID": "unit-test",
    "IMP_PARTICIPANT": "p",
    "IMP_STEP_S": "0.001",
    "IMP_PACING": "afap",
}


class Participant:
    def __init__(self, ports):
        self.ports = ports

    def step(self, t, inputs, outputs):
        pass


class Ports(unittest.TestCase):
    def test_a_port_carries_what_it_was_declared_with(self):
        port = imp_cosim.output("force", unit="N", start=2.5, len=3, feedthrough=True)
        self.assertEqual(
            (port.name, port.kind, port.unit, port.start, port.len, port.feedthrough),
            ("force", "output", "N", [2.5, 2.5, 2.5], 3, True),
        )
        self.assertEqual(repr(port), 'output("force", unit="N", len=3, feedthrough=True)')
        self.assertEqual(imp_cosim.input("u").kind, "input")
        self.assertEqual(imp_cosim.input("u").len, 1)

    def test_a_nameless_empty_or_non_finite_port_is_a_value_error(self):
        with self.assertRaisesRegex(ValueError, "needs a name"):
            imp_cosim.input("")
        with self.assertRaisesRegex(ValueError, "len ≥ 1"):
            imp_cosim.input("u", len=0)
        for start in (math.nan, math.inf):
            with self.assertRaisesRegex(ValueError, "finite values only"):
                imp_cosim.output("y", start=start)


class BeforeJoining(unittest.TestCase):
    def test_missing_settings_are_refused_naming_the_variable(self):
        with self.assertRaisesRegex(imp_cosim.RefusedError, "IMP_STEP_S is not set"):
            imp_cosim.run(Participant([imp_cosim.input("u")]), env={})
        bad = dict(SETTINGS, IMP_PACING="sometimes")
        with self.assertRaisesRegex(imp_cosim.RefusedError, "IMP_PACING=sometimes"):
            imp_cosim.run(Participant([imp_cosim.input("u")]), env=bad)

    def test_a_port_declared_twice_is_refused(self):
        twice = [imp_cosim.input("u"), imp_cosim.output("u")]
        with self.assertRaisesRegex(imp_cosim.RefusedError, "`u` twice"):
            imp_cosim.run(Participant(twice), env=SETTINGS)

    def test_ports_that_are_not_ports_are_a_type_error(self):
        with self.assertRaisesRegex(TypeError, "needs `ports`"):
            imp_cosim.run(object(), env=SETTINGS)
        with self.assertRaisesRegex(TypeError, "'u' is not an imp_cosim.input"):
            imp_cosim.run(Participant(["u"]), env=SETTINGS)

    def test_ports_may_be_a_method(self):
        class Twice:
            def ports(self):
                return [imp_cosim.input("u"), imp_cosim.input("u")]

            def step(self, t, inputs, outputs):
                pass

        with self.assertRaisesRegex(imp_cosim.RefusedError, "`u` twice"):
            imp_cosim.run(Twice(), env=SETTINGS)

    def test_an_exception_of_setup_refuses_the_run_before_joining(self):
        class Fussy(Participant):
            def setup(self, run):
                self.seen = (run.run_id, run.name, run.step_s, run.pacing)
                raise RuntimeError("step too coarse")

        fussy = Fussy([imp_cosim.input("u")])
        with self.assertRaisesRegex(
            imp_cosim.RefusedError, "setup: RuntimeError: step too coarse"
        ) as raised:
            imp_cosim.run(fussy, env=SETTINGS)
        self.assertEqual(fussy.seen, ("unit-test", "p", 0.001, "afap"))
        self.assertIsInstance(raised.exception.__cause__, RuntimeError)

    def test_the_exceptions_are_one_family(self):
        for name in ("RefusedError", "BusError", "OutputError", "Terminated"):
            self.assertTrue(issubclass(getattr(imp_cosim, name), imp_cosim.Error), name)


class Decorated(unittest.TestCase):
    def test_a_decorated_function_is_a_participant_and_still_a_function(self):
        @imp_cosim.participant([imp_cosim.input("u"), imp_cosim.output("y", feedthrough=True)])
        def double(t, inputs, outputs):
            outputs[0] = 2.0 * inputs[0]

        self.assertEqual([port.name for port in double.ports], ["u", "y"])
        outputs = np.zeros(1)
        double.step(0.0, np.array([1.5]), outputs)
        self.assertEqual(outputs[0], 3.0)
        double(0.0, np.array([2.5]), outputs)
        self.assertEqual(outputs[0], 5.0)

    def test_a_decorator_of_bad_ports_fails_where_it_is_written(self):
        with self.assertRaisesRegex(TypeError, "'u' is not an imp_cosim.input"):
            imp_cosim.participant(["u"])
        with self.assertRaisesRegex(TypeError, "decorates a function"):
            imp_cosim.participant([imp_cosim.input("u")])(3)


WAITING = """
import imp_cosim

@imp_cosim.participant([imp_cosim.input("u")])
def idle(t, inputs, outputs):
    pass

print("joining", flush=True)
imp_cosim.main(idle)
"""


ROOT = Path(__file__).resolve().parents[2]
ORCHESTRATOR = ROOT / "target/release/orchestrator"


class RunScenario(unittest.TestCase):
    """run_scenario drives the orchestrator binary (cargo build --release --workspace)."""

    def run_pi(self, overrides=None):
        return imp_cosim.run_scenario(
            ROOT / "scenarios/pi.toml",
            overrides=overrides,
            in_process=True,
            orchestrator=ORCHESTRATOR,
        )

    def test_overrides_reach_the_run_and_nothing_else_changes(self):
        plain = self.run_pi()
        same = self.run_pi({"controller.kp": 0.12})
        other = self.run_pi({"controller.kp": 0.13, "duration_s": 0.25})
        self.assertEqual(plain["summary"]["status"], "completed")
        self.assertEqual(len(plain["trace"]["velocity"]), 625)
        self.assertTrue(np.array_equal(plain["trace"]["velocity"], same["trace"]["velocity"]))
        self.assertEqual(len(other["trace"]["velocity"]), 250)
        self.assertFalse(np.array_equal(plain["trace"]["command"][:250], other["trace"]["command"]))
        self.assertTrue(Path(plain["out"], "trace.csv").is_file())

    def test_a_system_runs_on_the_bus_with_a_column_per_signal(self):
        result = imp_cosim.run_scenario(
            ROOT / "scenarios/systems/sensor.toml",
            args=["--pacing", "afap"],
            orchestrator=ORCHESTRATOR,
        )
        self.assertEqual(len(result["summary"]["participants"]), 3)
        self.assertIn("sensor.output", list(result["trace"]))
        self.assertIn("3 participants", result["report"])

    def test_a_bad_override_is_refused_naming_it_and_leaves_no_file(self):
        before = set(os.listdir(ROOT / "scenarios"))
        with self.assertRaisesRegex(imp_cosim.RefusedError, "cannot set `controller.kpp`"):
            self.run_pi({"controller.kpp": 1.0})
        with self.assertRaisesRegex(imp_cosim.RefusedError, "must be"):
            self.run_pi({"duration_s": -1.0})
        self.assertEqual(set(os.listdir(ROOT / "scenarios")), before)


def by_name(program):
    """examples/python-sdk/pi.py with its values read and written by port name."""
    edits = [
        ("class PI:\n", "class PI:\n    by_name = True\n"),
        ("float(inputs[0]), float(inputs[1])", 'inputs["reference"], inputs["velocity"]'),
        ("outputs[0] = ", 'outputs["command"] = '),
    ]
    for old, new in edits:
        assert old in program, old
        program = program.replace(old, new)
    return program


BAD_OUTPUT = """
import sys

import imp_cosim


@imp_cosim.participant(
    [
        imp_cosim.input("reference"),
        imp_cosim.input("velocity"),
        imp_cosim.output("command", feedthrough=True),
        imp_cosim.output("spread", len=2),
    ],
    by_name=True,
)
def step(t, inputs, outputs):
    outputs["command"] = 0.0
    WRITE


imp_cosim.main(step)
"""


class ByName(unittest.TestCase):
    """A participant with `by_name = True` reads and writes dicts by port name (runs on the bus:
    the orchestrator binary and the Python of this test)."""

    def system_with(self, directory, script, outputs=None):
        program = Path(directory, "participant.py")
        program.write_text(script)
        text = (ROOT / "scenarios/systems/python-pi.toml").read_text()
        command = '["python3", "examples/python-sdk/pi.py", "0.12", "0.8", "0.0625"]'
        self.assertIn(command, text)
        text = text.replace(command, f'["{sys.executable}", "{program}", "0.12", "0.8", "0.0625"]')
        if outputs is not None:
            declared = 'outputs = [{ name = "command", unit = "1", feedthrough = true }]'
            self.assertIn(declared, text)
            text = text.replace(declared, outputs)
        scenario = Path(directory, "system.toml")
        scenario.write_text(text)
        return scenario

    def run_system(self, scenario):
        return imp_cosim.run_scenario(
            scenario, args=["--pacing", "afap"], orchestrator=ORCHESTRATOR
        )

    def test_a_pi_by_name_gives_the_trace_of_the_pi_on_arrays(self):
        with tempfile.TemporaryDirectory() as directory:
            example = (ROOT / "examples/python-sdk/pi.py").read_text()
            arrays = self.run_system(self.system_with(directory, example))
            by_name_run = self.run_system(self.system_with(directory, by_name(example)))
        self.assertEqual(by_name_run["summary"]["status"], "completed")
        self.assertEqual(len(by_name_run["trace"]["controller.command"]), 625)
        for column in ["controller.command", "plant.velocity"]:
            self.assertTrue(
                np.array_equal(by_name_run["trace"][column], arrays["trace"][column]), column
            )

    def test_an_array_output_is_written_in_place_or_replaced_by_any_numbers(self):
        outputs = (
            'outputs = [{ name = "command", unit = "1", feedthrough = true }, '
            '{ name = "spread", len = 2 }]'
        )
        for write, expected in [
            ('outputs["spread"][0] = t', None),
            ('outputs["spread"] = __import__("numpy").arange(2)', [0.0, 1.0]),
            ('outputs["spread"] = (3, 4.5)', [3.0, 4.5]),
        ]:
            with tempfile.TemporaryDirectory() as directory:
                scenario = self.system_with(directory, BAD_OUTPUT.replace("WRITE", write), outputs)
                trace = self.run_system(scenario)["trace"]
            first, second = trace["controller.spread[0]"], trace["controller.spread[1]"]
            if expected is None:
                # A state output: what step k wrote is the value of tick k + 1.
                self.assertTrue(np.array_equal(first[1:], trace["t_s"][:-1]), write)
                self.assertTrue(np.all(second == 0.0), write)
            else:
                self.assertTrue(np.all(first[1:] == expected[0]), write)
                self.assertTrue(np.all(second[1:] == expected[1]), write)

    def test_a_missing_extra_or_ill_sized_output_stops_the_run_naming_it(self):
        outputs = (
            'outputs = [{ name = "command", unit = "1", feedthrough = true }, '
            '{ name = "spread", len = 2 }]'
        )
        for write, message in [
            ('outputs["spread"] = [1.0, 2.0, 3.0]', "output `spread` has 3 values; the port has 2"),
            ('outputs["comand"] = 1.0', "`comand` is no output of this participant (outputs: command, spread)"),
            ('outputs["command"] = "fast"', "output `command` must be a number, got 'fast'"),
            ('del outputs["spread"]', "output `spread` was taken out of the outputs"),
        ]:
            with tempfile.TemporaryDirectory() as directory:
                script = BAD_OUTPUT.replace("WRITE", write)
                scenario = self.system_with(directory, script, outputs)
                with self.assertRaises(imp_cosim.Error) as raised:
                    self.run_system(scenario)
                text = str(raised.exception)
                self.assertIn("participant `controller` at tick 0: " + message, text)


class Signals(unittest.TestCase):
    """A participant waiting to join a run that is not there (yet) ends on a signal at once."""

    def ended_by(self, sig):
        env = {**os.environ, **SETTINGS, "IMP_RUN_ID": f"unit-test-{os.getpid()}-{int(sig)}"}
        child = subprocess.Popen(
            [sys.executable, "-c", WAITING],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.assertEqual(child.stdout.readline(), "joining\n")
        time.sleep(0.3)
        sent = time.monotonic()
        child.send_signal(sig)
        _, stderr = child.communicate(timeout=10)
        return child.returncode, stderr, time.monotonic() - sent

    def test_ctrl_c_ends_it_with_130(self):
        code, stderr, after = self.ended_by(signal.SIGINT)
        self.assertEqual(code, 130, stderr)
        self.assertIn("error: terminated by SIGINT", stderr)
        self.assertLess(after, 2.0)

    def test_sigterm_ends_it_with_143(self):
        code, stderr, after = self.ended_by(signal.SIGTERM)
        self.assertEqual(code, 143, stderr)
        self.assertIn("error: terminated by SIGTERM", stderr)
        self.assertLess(after, 2.0)


if __name__ == "__main__":
    unittest.main()
