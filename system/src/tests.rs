use crate::*;

fn at(line: usize) -> Location {
    Location::new("s.toml", Some(line))
}

fn participant(name: &str, ports: Vec<Port>, line: usize) -> Participant {
    Participant {
        name: name.into(),
        kind: "test".into(),
        ports,
        location: at(line),
    }
}

fn connect(from: &str, to: &[&str], line: usize) -> Connection {
    Connection {
        from: PortRef::parse(from).unwrap(),
        to: to.iter().map(|t| PortRef::parse(t).unwrap()).collect(),
        location: at(line),
    }
}

/// The IMP loop's shape: a plant whose outputs are its state, a controller that answers
/// within the tick.
fn imp_loop() -> System {
    System {
        participants: vec![
            participant(
                "plant",
                vec![
                    Port::input("command", None, 0.0),
                    Port::state_output("velocity", Some("1")),
                ],
                1,
            ),
            participant(
                "controller",
                vec![
                    Port::input("velocity", Some("1"), 0.0),
                    Port::feedthrough_output("command", None),
                ],
                5,
            ),
        ],
        connections: vec![
            connect("plant.velocity", &["controller.velocity"], 9),
            connect("controller.command", &["plant.command"], 12),
        ],
        master: Master::GaussSeidel,
    }
}

fn error(system: &System) -> String {
    system.plan().unwrap_err().to_string()
}

#[test]
fn the_imp_loop_steps_the_controller_before_the_plant() {
    let plan = imp_loop().plan().unwrap();
    assert_eq!(plan.order, vec![1, 0]);
    // plant.command (port 0) reads controller.command (port 1).
    assert_eq!(
        plan.sources[0][0],
        Some(Source {
            participant: 1,
            port: 1
        })
    );
    assert_eq!(plan.sources[0][1], None, "an output has no source");
}

#[test]
fn order_follows_feedthrough_through_a_chain() {
    // plant -> sensor (feedthrough) -> controller (feedthrough) -> plant.
    let mut system = imp_loop();
    system.participants.insert(
        0,
        participant(
            "sensor",
            vec![
                Port::input("input", None, 0.0),
                Port::feedthrough_output("output", None),
            ],
            20,
        ),
    );
    system.connections[0] = connect("plant.velocity", &["sensor.input"], 9);
    system
        .connections
        .push(connect("sensor.output", &["controller.velocity"], 14));
    let plan = system.plan().unwrap();
    let names: Vec<_> = plan
        .order
        .iter()
        .map(|&p| system.participants[p].name.as_str())
        .collect();
    assert_eq!(names, ["sensor", "controller", "plant"]);
}

#[test]
fn two_sources_name_the_input_and_both_connections() {
    let mut system = imp_loop();
    system
        .connections
        .push(connect("plant.velocity", &["controller.velocity"], 15));
    let message = error(&system);
    assert!(
        message.starts_with("s.toml:15: input `controller.velocity` has two sources"),
        "{message}"
    );
    assert!(message.contains("at s.toml:9"), "{message}");
}

#[test]
fn missing_participant_and_port_are_named_with_the_connection() {
    let mut system = imp_loop();
    system.connections[0] = connect("plant.velocity", &["sensor.input"], 9);
    let message = error(&system);
    assert!(message.starts_with("s.toml:9:"), "{message}");
    assert!(
        message.contains("no participant `sensor` (participants: plant, controller)"),
        "{message}"
    );
    system.connections[0] = connect("plant.speed", &["controller.velocity"], 9);
    let message = error(&system);
    assert!(
        message.contains("`plant.speed`, but `plant` has no such port"),
        "{message}"
    );
    assert!(message.contains("output velocity"), "{message}");
}

#[test]
fn direction_is_checked() {
    let mut system = imp_loop();
    system.connections[0] = connect("controller.velocity", &["plant.command"], 9);
    assert!(error(&system).contains("`controller.velocity` is an input"));
    let mut system = imp_loop();
    system.connections[0] = connect("plant.velocity", &["controller.command"], 9);
    assert!(error(&system).contains("ends at an input; `controller.command` is an output"));
}

#[test]
fn type_and_length_mismatches_are_refused() {
    let mut system = imp_loop();
    system.participants[0].ports[1] = Port::state_output("velocity", None).array(3);
    let message = error(&system);
    assert!(
        message
            .contains("type mismatch: `plant.velocity` is [f64; 3], `controller.velocity` is f64"),
        "{message}"
    );
    system.participants[1].ports[0] = Port::input("velocity", None, 0.0).array(2);
    let message = error(&system);
    assert!(
        message.contains("array-length mismatch: `plant.velocity` is [f64; 3], `controller.velocity` is [f64; 2]"),
        "{message}"
    );
}

#[test]
fn duplicate_names_are_refused() {
    let mut system = imp_loop();
    system.participants[1].name = "plant".into();
    assert_eq!(
        error(&system),
        "s.toml:5: participant `plant` is declared twice (first at s.toml:1)"
    );
    let mut system = imp_loop();
    system.participants[0]
        .ports
        .push(Port::input("command", None, 1.0));
    assert!(error(&system).contains("declares port `command` twice"));
}

#[test]
fn an_algebraic_loop_is_named_and_jacobi_accepts_it() {
    let mut system = imp_loop();
    system.participants[0].ports[1].feedthrough = true;
    let message = error(&system);
    assert!(message.contains("algebraic loop"), "{message}");
    assert!(
        message
            .contains("controller.command -> plant.command, plant.velocity -> controller.velocity")
            || message.contains(
                "plant.velocity -> controller.velocity, controller.command -> plant.command"
            ),
        "{message}"
    );
    system.master = Master::Jacobi;
    assert_eq!(system.plan().unwrap().order, vec![0, 1]);
}

#[test]
fn a_self_loop_is_an_algebraic_loop() {
    let system = System {
        participants: vec![participant(
            "gain",
            vec![
                Port::input("u", None, 0.0),
                Port::feedthrough_output("y", None),
            ],
            3,
        )],
        connections: vec![connect("gain.y", &["gain.u"], 7)],
        master: Master::GaussSeidel,
    };
    assert!(error(&system).contains("algebraic loop"));
    assert!(error(&system).contains("gain.y -> gain.u"));
}

/// x_{k+1} = x_k + u_k; output x (no feedthrough).
struct Accumulator(f64);
impl Model for Accumulator {
    fn publish(&mut self, _: u64, outputs: &mut [f64]) -> Result<(), StepError> {
        outputs[0] = self.0;
        Ok(())
    }
    fn step(&mut self, _: u64, inputs: &[f64], _: &mut [f64]) -> Result<(), StepError> {
        self.0 += inputs[0];
        Ok(())
    }
}

/// y = 1 - 0.5·x (feedthrough), failing on a negative input.
struct Law;
impl Model for Law {
    fn publish(&mut self, _: u64, _: &mut [f64]) -> Result<(), StepError> {
        Ok(())
    }
    fn step(&mut self, _: u64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
        if inputs[0] < 0.0 {
            return Err("negative input".into());
        }
        outputs[0] = 1.0 - 0.5 * inputs[0];
        Ok(())
    }
}

fn run(system: &System, ticks: u64) -> Vec<Vec<f64>> {
    let plan = system.plan().unwrap();
    let mut executor = Executor::new(
        system,
        &plan,
        vec![Box::new(Accumulator(0.0)), Box::new(Law)],
    );
    (0..ticks)
        .map(|k| {
            executor.tick(k).unwrap();
            executor.outputs().to_vec()
        })
        .collect()
}

#[test]
fn gauss_seidel_and_jacobi_tick_as_documented() {
    let system = imp_loop();
    // Gauss-Seidel: u_k = 1 - x_k/2, x_{k+1} = x_k + u_k.
    let mut x = 0.0;
    let mut expected = Vec::new();
    for _ in 0..5 {
        let u = 1.0 - 0.5 * x;
        expected.push(vec![x, u]);
        x += u;
    }
    assert_eq!(run(&system, 5), expected);
    // Jacobi: the plant reads the command of the previous tick (start value 0 at tick 0); the
    // controller reads the plant's state output at t_k.
    let jacobi = System {
        master: Master::Jacobi,
        ..system
    };
    let (mut x, mut previous_u) = (0.0, 0.0);
    let mut expected = Vec::new();
    for _ in 0..5 {
        let u = 1.0 - 0.5 * x;
        expected.push(vec![x, u]);
        x += previous_u;
        previous_u = u;
    }
    assert_eq!(run(&jacobi, 5), expected);
}

#[test]
fn an_unconnected_input_keeps_its_start_value() {
    let mut system = imp_loop();
    system.connections.truncate(1);
    system.participants[0].ports[0].start = vec![0.25];
    let rows = run(&system, 3);
    assert_eq!(
        rows.iter().map(|r| r[0]).collect::<Vec<_>>(),
        [0.0, 0.25, 0.5]
    );
}

#[test]
fn a_failing_model_is_named() {
    let mut system = imp_loop();
    system.participants[0].ports[1].start = vec![0.0];
    let plan = system.plan().unwrap();
    let mut executor = Executor::new(
        &system,
        &plan,
        vec![Box::new(Accumulator(-1.0)), Box::new(Law)],
    );
    let message = executor.tick(0).unwrap_err().to_string();
    assert_eq!(
        message,
        "participant `controller` at tick 0: negative input"
    );
}

#[test]
fn signal_names_cover_every_output_value() {
    let mut system = imp_loop();
    system.participants[0]
        .ports
        .push(Port::state_output("pressure", Some("Pa")).array(2));
    assert_eq!(
        system.signal_names(),
        [
            "plant.velocity",
            "plant.pressure[0]",
            "plant.pressure[1]",
            "controller.command"
        ]
    );
}

#[test]
fn arrays_travel_whole() {
    // A 3-element state output into a 3-element input of a summing law.
    struct Source3;
    impl Model for Source3 {
        fn publish(&mut self, tick: u64, outputs: &mut [f64]) -> Result<(), StepError> {
            outputs.copy_from_slice(&[tick as f64, 10.0, 100.0]);
            Ok(())
        }
        fn step(&mut self, _: u64, _: &[f64], _: &mut [f64]) -> Result<(), StepError> {
            Ok(())
        }
    }
    struct Sum;
    impl Model for Sum {
        fn publish(&mut self, _: u64, _: &mut [f64]) -> Result<(), StepError> {
            Ok(())
        }
        fn step(&mut self, _: u64, inputs: &[f64], outputs: &mut [f64]) -> Result<(), StepError> {
            outputs[0] = inputs.iter().sum();
            Ok(())
        }
    }
    let system = System {
        participants: vec![
            participant("a", vec![Port::state_output("y", None).array(3)], 1),
            participant(
                "b",
                vec![
                    Port::input("u", None, 0.0).array(3),
                    Port::feedthrough_output("sum", None),
                ],
                2,
            ),
        ],
        connections: vec![connect("a.y", &["b.u"], 3)],
        master: Master::GaussSeidel,
    };
    let plan = system.plan().unwrap();
    let mut executor = Executor::new(&system, &plan, vec![Box::new(Source3), Box::new(Sum)]);
    executor.tick(2).unwrap();
    assert_eq!(executor.outputs(), [2.0, 10.0, 100.0, 112.0]);
}

#[test]
fn wiring_splits_each_participants_outputs_by_feedthrough() {
    let mut system = imp_loop();
    system.participants[0]
        .ports
        .push(Port::state_output("pressure", Some("Pa")).array(2));
    let plan = system.plan().unwrap();
    let wiring = Wiring::new(&system, &plan);
    let (plant, controller) = (&wiring.seats[0], &wiring.seats[1]);
    assert_eq!(plant.outputs, 0..3);
    assert_eq!(plant.state, vec![0..1, 1..3]);
    assert!(plant.feedthrough.is_empty());
    assert_eq!(controller.outputs, 3..4);
    assert_eq!(controller.feedthrough, vec![0..1]);
    assert!(controller.state.is_empty());
    // plant.command reads controller.command; controller.velocity reads plant.velocity.
    let outputs = [0.5, 1.0, 2.0, 7.0];
    let mut inputs = plant.inputs_start.clone();
    plant.read(&outputs, &mut inputs).unwrap();
    assert_eq!(inputs, [7.0]);
    let mut inputs = controller.inputs_start.clone();
    controller.read(&outputs, &mut inputs).unwrap();
    assert_eq!(inputs, [0.5]);
}

#[test]
fn the_port_list_names_kind_name_and_array_length() {
    let ports = [
        Port::input("command", None, 0.0),
        Port::state_output("pressure", Some("Pa")).array(3),
        Port::parameter("gain", None, 2.0),
    ];
    assert_eq!(
        port_list(&ports),
        "input command, output pressure: [f64; 3], parameter gain"
    );
}

#[test]
fn a_non_finite_value_stops_the_run_on_a_connection_only() {
    for master in [Master::GaussSeidel, Master::Jacobi] {
        let system = System {
            master,
            ..imp_loop()
        };
        let plan = system.plan().unwrap();
        let models: Vec<Box<dyn Model>> = vec![Box::new(Accumulator(f64::NAN)), Box::new(Law)];
        let mut executor = Executor::new(&system, &plan, models);
        let error = executor.tick(0).unwrap_err();
        assert_eq!(
            error.to_string(),
            "participant `plant` at tick 0: output `velocity` is NaN, read by \
             `controller.velocity`: the bus takes finite values only",
            "{master}"
        );

        // Unconnected, the same output is traced as it is.
        let mut unconnected = system.clone();
        unconnected.connections.remove(0);
        let plan = unconnected.plan().unwrap();
        let models: Vec<Box<dyn Model>> = vec![Box::new(Accumulator(f64::NAN)), Box::new(Law)];
        let mut executor = Executor::new(&unconnected, &plan, models);
        executor.tick(0).unwrap();
        assert!(executor.outputs()[0].is_nan(), "{master}");
    }
}

#[test]
fn the_element_of_an_array_port_is_named() {
    let system = System {
        participants: vec![
            participant("source", vec![Port::state_output("x", None).array(3)], 1),
            participant("sink", vec![Port::input("u", None, 0.0).array(3)], 2),
        ],
        connections: vec![connect("source.x", &["sink.u"], 3)],
        master: Master::GaussSeidel,
    };
    let wiring = Wiring::new(&system, &system.plan().unwrap());
    let mut inputs = [0.0; 3];
    let error = wiring.seats[1]
        .read(&[1.0, 2.0, f64::NEG_INFINITY], &mut inputs)
        .unwrap_err();
    assert_eq!(
        error.to_string(),
        "output `x[2]` is -inf, read by `sink.u`: the bus takes finite values only"
    );
    wiring.seats[1].read(&[1.0, 2.0, 3.0], &mut inputs).unwrap();
    assert_eq!(inputs, [1.0, 2.0, 3.0]);
}
