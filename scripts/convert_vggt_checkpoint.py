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


def load_state_dict(path, allow_pickle=False):
    """The state_dict of a checkpoint ({'model': ...} and Lightning's {'state_dict': ...} too).
    Only tensors and plain containers are unpickled unless allow_pickle (a checkpoint you trust
    that also holds other Python objects, such as Lightning's hyper-parameters)."""
    try:
        obj = torch.load(path, map_location="cpu", weights_only=not allow_pickle)
    except TypeError:  # torch < 1.13
        obj = torch.load(path, map_location="cpu")
    except Exception as e:  # noqa: BLE001 - weights_only refuses other objects
        if allow_pickle:
            raise
        sys.exit(f"{path}: holds more than tensors ({type(e).__name__}: {str(e)[:200]}); if you trust the file, "
                 "rerun with --allow-pickle")
    for key in ("model", "state_dict"):
        if isinstance(obj, dict) and key in obj and isinstance(obj[key], dict):
            obj = obj[key]
    if not isinstance(obj, dict) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        sys.exit(f"{path}: not a state_dict of tensors")
    return obj


def write_safetensors(path, state, dtype, metadata):
    """Every tensor of `state` under its own name, sorted, as `dtype` (a key of DTYPES)."""
    torch_dtype, st_dtype = DTYPES[dtype]
    header, blobs, offset = {}, [], 0
    for name in sorted(state):
        t = state[name].detach().to(torch_dtype).contiguous()
        raw = t.view(torch.int16) if torch_dtype == torch.bfloat16 else t
        data = raw.numpy().tobytes()
        header[name] = {"dtype": st_dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = metadata
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for data in blobs:
            f.write(data)
    n = sum(v.numel() for v in state.values())
    print(f"wrote {path}: {len(state)} tensors, {n:,} parameters ({st_dtype})")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="model.pt of facebook/VGGT-1B")
    parser.add_argument("output", help="output .safetensors")
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="f32")
    parser.add_argument("--allow-pickle", action="store_true", help="unpickle more than tensors (trusted files)")
    args = parser.parse_args()

    state = load_state_dict(args.checkpoint, args.allow_pickle)
    write_safetensors(args.output, state, args.dtype, {"source": args.checkpoint, "format": "pt"})
    if len(state) != 1797:
        print(f"note: the released VGGT-1B has 1797 tensors, this checkpoint has {len(state)}")


if __name__ == "__main__":
    main()
