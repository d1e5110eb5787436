#!/usr/bin/env python3
"""Tells whether two model files hold the same model: the same tensor bytes and the
same value for every metadata entry. Byte equality of the files is too strict: the
safetensors writer stores the metadata map in no fixed order, so two runs of the same
training write the same entries in a different order.

Usage: python3 scripts/same_model.py A.safetensors B.safetensors   (exit 0 = same model)
"""
import json
import struct
import sys


def load(path):
    raw = open(path, 'rb').read()
    n = struct.unpack('<Q', raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    # tensor entries (dtype, shape, offsets) and their bytes
    tensors = {k: v for k, v in header.items() if k != '__metadata__'}
    return header, (json.dumps(tensors, sort_keys=True), raw[8 + n:])
a, ta = load(sys.argv[1])
b, tb = load(sys.argv[2])
same = ta == tb
print("tensors identical:", same)
ma = a.get('__metadata__', {})
mb = b.get('__metadata__', {})
for k in sorted(set(ma)|set(mb)):
    if ma.get(k) != mb.get(k):
        same = False
        print("meta differs:", k, str(ma.get(k))[:300], "|", str(mb.get(k))[:300])
print("same model" if same else "different models")
sys.exit(0 if same else 1)
