#!/usr/bin/env python3
"""Convert the released VGGT checkpoint (model.pt) to safetensors for magist3r.

    # https://huggingface.co/facebook/VGGT-1B/resolve/main/model.pt
    python3 scripts/convert_vggt_checkpoint.py model.pt vggt_1b.safetensors

Needs Python with torch (the `safetensors` package is not needed: the format
is written directly). Every tensor of the state_dict is kept under its own name
(the track head too; magist3r ignores track_head.*). --dtype f16/bf16 halves
the file; magist3r converts to float32 when loading.
"""
import argparse
import json
import struct
import sys

import torch

DTYPES = {"f32": (torch.float32, "F32"), "f16": (torch.float16, "F16"), "bf16": (torch.bfloat16, "BF16")}


def load_state_dict(path):
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except TypeError:  # torch < 1.13
        obj = torch.load(path, map_location="cpu")
    for key in ("model", "state_dict"):
        if isinstance(obj, dict) and key in obj and isinstance(obj[key], dict):
            obj = obj[key]
    if not isinstance(obj, dict) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        sys.exit(f"{path}: not a state_dict of tensors")
    return obj


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="model.pt of facebook/VGGT-1B")
    parser.add_argument("output", help="output .safetensors")
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="f32")
    args = parser.parse_args()

    torch_dtype, st_dtype = DTYPES[args.dtype]
    state = load_state_dict(args.checkpoint)
    header, blobs, offset = {}, [], 0
    for name in sorted(state):
        t = state[name].detach().to(torch_dtype).contiguous()
        raw = t.view(torch.int16) if torch_dtype == torch.bfloat16 else t
        data = raw.numpy().tobytes()
        header[name] = {"dtype": st_dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = {"source": args.checkpoint, "format": "pt"}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(args.output, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for data in blobs:
            f.write(data)
    n = sum(v.numel() for v in state.values())
    print(f"wrote {args.output}: {len(state)} tensors, {n:,} parameters ({st_dtype})")
    if len(state) != 1797:
        print(f"note: the released VGGT-1B has 1797 tensors, this checkpoint has {len(state)}")


if __name__ == "__main__":
    main()
