#!/usr/bin/env python3
"""Convert any released checkpoint magist3r reads to safetensors: VGGT (model.pt), VGGT-Omega
(vggt_omega_1b_416_reproduce.pt), SALAD (dino_salad*.ckpt) or MAGMA (magist3r.pth).

    python3 scripts/convert_checkpoint.py CHECKPOINT OUT.safetensors [--kind auto] [--dtype f32]

The kind is found from the tensor names (--kind auto) or given. Names are kept; what the network's
own converter drops is dropped here too (SALAD: everything but backbone.* and aggregator.*, from
Lightning's state_dict; MAGMA: enc_blocks.*). The per-network scripts (convert_vggt_checkpoint.py,
convert_vggt_omega_checkpoint.py, convert_salad_checkpoint.py, convert_magma_checkpoint.py) do the
same for one kind each. Needs Python with torch; --allow-pickle for trusted files that hold more
than tensors (Lightning and the MAGiSt3R release's .pth do).
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from convert_vggt_checkpoint import DTYPES, load_state_dict, write_safetensors  # noqa: E402

KINDS = ("vggt", "vggt-omega", "salad", "magma")


def detect(state):
    """The checkpoint's kind from its tensor names, or None."""
    if "fusion.pose_pos_embed" in state:
        return "magma"
    if "aggregator.score.3.weight" in state and "backbone.model.cls_token" in state:
        return "salad"
    if "aggregator.camera_token" in state:
        if any(k.startswith("aggregator.inter_frame_blocks.") for k in state) or "aggregator.rope_embed.periods" in state:
            return "vggt-omega"
        return "vggt"
    return None


def select(kind, state):
    """The tensors magist3r loads for `kind`, and how many were dropped."""
    if kind == "salad":
        kept = {k: v for k, v in state.items() if k.startswith(("backbone.", "aggregator."))}
    elif kind == "magma":
        kept = {k: v for k, v in state.items() if not k.startswith("enc_blocks")}
    else:
        kept = dict(state)
    return kept, len(state) - len(kept)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint")
    parser.add_argument("output")
    parser.add_argument("--kind", choices=("auto",) + KINDS, default="auto")
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="f32")
    parser.add_argument("--allow-pickle", action="store_true", help="unpickle more than tensors (trusted files)")
    args = parser.parse_args()
    state = load_state_dict(args.checkpoint, args.allow_pickle)
    found = detect(state)
    kind = found if args.kind == "auto" else args.kind
    if kind is None:
        sys.exit(f"{args.checkpoint}: not a checkpoint of {', '.join(KINDS)} (no aggregator.camera_token, "
                 "aggregator.score.3.weight with backbone.model.cls_token, or fusion.pose_pos_embed); pass --kind to force")
    if found is not None and found != kind:
        sys.exit(f"{args.checkpoint}: looks like {found}, not {kind}")
    kept, dropped = select(kind, state)
    if dropped:
        print(f"{kind}: dropped {dropped} tensors that magist3r does not load")
    write_safetensors(args.output, kept, args.dtype, {"source": args.checkpoint, "format": kind})


if __name__ == "__main__":
    main()
