#!/usr/bin/env python3
"""Convert the released MAGMA checkpoint (magist3r.pth of the MAGiSt3R release) to safetensors for
magist3r (`magist3r magma`, `magist3r run --align magma`).

    python3 scripts/convert_magma_checkpoint.py magist3r.pth magma.safetensors

Needs Python with torch. The checkpoint is {'model': state_dict} (the authors' load_model reads
state['model']); it is unwrapped. The image encoder's blocks ('enc_blocks.*'), which the released
model does not use and load_model drops, are dropped here too and counted; every other tensor is
kept under its own name. --dtype f16 halves the file; magist3r converts to float32 when loading.
The authors' file holds more than tensors: pass --allow-pickle for the file you downloaded from them.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from convert_vggt_checkpoint import DTYPES, load_state_dict, write_safetensors  # noqa: E402

RELEASED_TENSORS = 694  # data/magma/magma_state_dict.tsv


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="magist3r.pth")
    parser.add_argument("output", help="output .safetensors")
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="f32")
    parser.add_argument("--allow-pickle", action="store_true", help="unpickle more than tensors (trusted files)")
    args = parser.parse_args()

    state = load_state_dict(args.checkpoint, args.allow_pickle)
    if "fusion.pose_pos_embed" not in state or "mv_dec_blocks1.0.cross_attn.projq.weight" not in state:
        sys.exit(f"{args.checkpoint}: no 'fusion.pose_pos_embed' or 'mv_dec_blocks1.0.cross_attn.projq.weight': "
                 "not a MAGMA checkpoint")
    kept = {k: v for k, v in state.items() if not k.startswith("enc_blocks")}
    dropped = len(state) - len(kept)
    if dropped:
        print(f"dropped {dropped} enc_blocks.* tensors (not used by the released model)")
    write_safetensors(args.output, kept, args.dtype, {"source": args.checkpoint, "format": "magma-pth"})
    if len(kept) != RELEASED_TENSORS:
        print(f"note: the released MAGMA has {RELEASED_TENSORS} tensors besides enc_blocks.*, this one {len(kept)}")


if __name__ == "__main__":
    main()
