#!/usr/bin/env python3
"""Convert the released VGGT-Omega checkpoint to safetensors for magist3r.

    # vggt_omega_1b_416_reproduce.pt of the MAGiSt3R release (github.com/ZoranGong/magist3r)
    python3 scripts/convert_vggt_omega_checkpoint.py vggt_omega_1b_416_reproduce.pt vggt_omega_1b.safetensors

Needs Python with torch only (the safetensors format is written directly). The file may hold the
state_dict itself or {'model': state_dict} (as the MAGiSt3R release does); every tensor is kept
under its own name, buffers included (the qkv bias masks and RoPE periods are part of the
state_dict and magist3r loads them). The names are checked against
data/vggt_omega/vggt_omega_1b_state_dict.tsv when it is found. --dtype f16/bf16 halves the file;
magist3r converts to float32 when loading.
"""
import argparse
import json
import os
import struct
import sys

import torch

DTYPES = {"f32": (torch.float32, "F32"), "f16": (torch.float16, "F16"), "bf16": (torch.bfloat16, "BF16")}
TSV = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "vggt_omega",
                   "vggt_omega_1b_state_dict.tsv")


def load_state_dict(path):
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except TypeError:  # torch < 1.13
        obj = torch.load(path, map_location="cpu")
    for key in ("model", "state_dict"):
        if isinstance(obj, dict) and key in obj and isinstance(obj[key], dict):
            obj = obj[key]
    if not isinstance(obj, dict) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        sys.exit(f"{path}: not a state_dict of tensors (nor {{'model': state_dict}})")
    return obj


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="vggt_omega_1b_416_reproduce.pt")
    parser.add_argument("output", help="output .safetensors")
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="f32")
    args = parser.parse_args()

    torch_dtype, st_dtype = DTYPES[args.dtype]
    state = load_state_dict(args.checkpoint)
    if os.path.exists(TSV):
        with open(TSV) as f:
            released = {line.split("\t")[0]: line.split("\t")[1].strip() for line in f
                        if line.strip() and not line.startswith("#")}
        missing = sorted(set(released) - set(state))
        extra = sorted(set(state) - set(released))
        shapes = sorted(n for n in set(released) & set(state) if str(tuple(state[n].shape)) != released[n])
        for title, names in (("missing", missing), ("not in the released model", extra), ("other shape", shapes)):
            if names:
                print(f"note: {len(names)} tensors {title}, e.g. {names[:3]}")
    header, blobs, offset = {}, [], 0
    for name in sorted(state):
        t = state[name].detach().to(torch_dtype).contiguous()
        raw = t.view(torch.int16) if torch_dtype == torch.bfloat16 else t
        data = raw.numpy().tobytes()
        header[name] = {"dtype": st_dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = {"source": os.path.basename(args.checkpoint), "format": "pt"}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(args.output, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for data in blobs:
            f.write(data)
    n = sum(v.numel() for v in state.values())
    print(f"wrote {args.output}: {len(state)} tensors, {n:,} values ({st_dtype})")
    if len(state) != 1411:
        print(f"note: the released VGGT-Omega 1B has 1411 tensors, this checkpoint has {len(state)}")


if __name__ == "__main__":
    main()
