"""Encryption check of scripts/cross-host.sh: which f64 values of trace rows appear, as their
8 little-endian bytes, in a packet capture of the link.

Usage: cross_host_capture.py TRACE.csv PLAIN.pcap TLS.pcap OUT.json

A value counts for a row only if the plain-TCP capture of the same scenario shows it (so the
check can fail); the TLS capture must show none of them.
"""

import json
import struct
import sys

trace, plain_pcap, tls_pcap, out = sys.argv[1:]
rows = [line.rstrip("\n").split(",") for line in open(trace)][1:]
plain, tls = open(plain_pcap, "rb").read(), open(tls_pcap, "rb").read()
# Ten rows spread over the run; tick and t_s (the tick count scaled) are left out.
picked = [rows[i * (len(rows) - 1) // 9] for i in range(10)]
shown = in_tls = 0
examples = []
for row in picked:
    for text in row[2:]:
        value = float(text)
        if value in (0.0, 1.0, -1.0) or value != value:
            continue  # too common (or NaN, whose bits the CSV does not keep) to tell
        pattern = struct.pack("<d", value)
        if pattern in plain:
            shown += 1
            in_tls += pattern in tls
            if len(examples) < 3:
                examples.append({"tick": int(row[0]), "value": text, "bytes": pattern.hex()})
result = {"rows": len(picked), "values_in_plain_capture": shown, "of_those_in_tls_capture": in_tls,
          "plain_capture_bytes": len(plain), "tls_capture_bytes": len(tls), "examples": examples}
json.dump(result, open(out, "w"), indent=1)
print(json.dumps(result))
sys.exit(0 if shown >= 10 and in_tls == 0 else 1)
