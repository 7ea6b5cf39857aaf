#!/usr/bin/env python3
"""Manual wire check of the net-secure profile (needs root or CAP_NET_RAW; not a meson test).

Captures UDP on lo for SECONDS and counts packets holding the plaintext byte patterns the
security test writes: force_left_N, force_right_N = 100 N, 100 N (the permitted, encrypted
TieRodCommand), 9999 N, 9999 N (the unauthenticated writer, plain) and the ServiceStatus name
"test-shaper" (open topic, plain). Run it next to the test:
  sudo python3 tests/integration/security_sniff.py 16 &
  build/tests/integration/test_security --script scripts/make-security.sh --deploy deploy --domain 73
Expected: ok100 == 0 while rogue9999 > 0 and status_str > 0.
"""
import socket
import struct
import sys
import time

seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 16.0
s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(3))  # ETH_P_ALL
s.bind(("lo", 0))
s.settimeout(0.5)
patterns = {"ok100": struct.pack("<dd", 100.0, 100.0), "rogue9999": struct.pack("<dd", 9999.0, 9999.0),
            "status_str": b"test-shaper"}
n = dict.fromkeys(["packets"] + list(patterns), 0)
t_end = time.time() + seconds
while time.time() < t_end:
    try:
        pkt, addr = s.recvfrom(65535)
    except socket.timeout:
        continue
    if addr[2] == socket.PACKET_OUTGOING:  # lo shows every packet twice
        continue
    n["packets"] += 1
    for k, p in patterns.items():
        if p in pkt:
            n[k] += 1
print(n)
sys.exit(0 if n["ok100"] == 0 else 1)
