"""An intruder on the cross-host link (scripts/cross-host.sh, host C): raw zenoh, not our code.

Tries to join host A's link endpoint as a zenoh peer and, if it gets in, subscribes to every
key and liveliness token for a while. Writes what happened as JSON:
{"case", "endpoint", "tcp_reachable", "connected", "error", "refused_after_s", "samples",
"keys"}.

Cases:
  no-cert   TLS, trusting the lab's CA (its certificate is no secret), no client certificate;
  other-ca  TLS with a certificate and key of another CA (also trusting the lab's CA);
  plain     plain TCP at the same port.
"""

import argparse
import json
import socket
import time

import zenoh

parser = argparse.ArgumentParser()
parser.add_argument("--case", required=True, choices=["no-cert", "other-ca", "plain"])
parser.add_argument("--address", required=True, help="HOST:PORT of host A's endpoint")
parser.add_argument("--lab-ca", required=True, help="the lab's ca.pem")
parser.add_argument("--cert", help="other-ca: the foreign certificate")
parser.add_argument("--key", help="other-ca: its key")
parser.add_argument("--listen-s", type=float, default=3.0)
parser.add_argument("--out", required=True)
args = parser.parse_args()

endpoint = ("tcp/" if args.case == "plain" else "tls/") + args.address
tls = {"root_ca_certificate": args.lab_ca, "enable_mtls": args.case == "other-ca"}
if args.case == "other-ca":
    tls.update(connect_certificate=args.cert, connect_private_key=args.key)
config = {
    "mode": "peer",
    "connect": {"endpoints": [endpoint], "timeout_ms": 2000, "exit_on_failure": True},
    "listen": {"endpoints": []},
    "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    "transport": {"link": {"tls": tls}},
}
result = {"case": args.case, "endpoint": endpoint, "connected": False, "error": "", "samples": 0, "keys": []}
# The port is reachable from here: a refusal below is the endpoint's, not the network's.
host, port = args.address.rsplit(":", 1)
try:
    socket.create_connection((host, int(port)), timeout=2).close()
    result["tcp_reachable"] = True
except OSError as e:
    result["tcp_reachable"] = False
    result["tcp_error"] = str(e)
began = time.monotonic()
try:
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(config)))
except Exception as e:  # zenoh raises its ZError: the connection was refused
    result["error"] = str(e).splitlines()[0] if str(e) else type(e).__name__
    result["refused_after_s"] = round(time.monotonic() - began, 3)
else:
    result["connected"] = True
    keys = set()

    def heard(sample):
        result["samples"] += 1
        keys.add(str(sample.key_expr))

    subscriber = session.declare_subscriber("**", heard)
    tokens = session.liveliness().declare_subscriber("**", heard, history=True)
    time.sleep(args.listen_s)
    result["keys"] = sorted(keys)[:20]
    session.close()
json.dump(result, open(args.out, "w"), indent=1)
print(json.dumps(result))
