#!/usr/bin/env python3
"""Convert a released SALAD checkpoint to safetensors for magist3r (`magist3r salad`, the SALAD
place recognition and MAGMA's spatial tokens).

    # dino_salad_2048_64.ckpt of the MAGiSt3R release, or dino_salad.ckpt of serizba/salad
    python3 scripts/convert_salad_checkpoint.py dino_salad.ckpt dino_salad.safetensors

Needs Python with torch. The checkpoint is a PyTorch Lightning file (the weights under
'state_dict') or a bare state_dict. The tensors of the backbone ('backbone.model.*', DINOv2) and
of the aggregator ('aggregator.*') are kept under their own names, as the MAGiSt3R SaladWrapper
loads them; anything else (training state) is dropped and listed.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from convert_vggt_checkpoint import DTYPES, load_state_dict, write_safetensors  # noqa: E402

KEPT = ("backbone.", "aggregator.")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="the SALAD .ckpt")
    parser.add_argument("output", help="output .safetensors")
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="f32")
    parser.add_argument("--allow-pickle", action="store_true",
                        help="unpickle more than tensors (Lightning checkpoints hold hyper-parameters; trusted files)")
    args = parser.parse_args()

    state = load_state_dict(args.checkpoint, args.allow_pickle)
    kept = {k: v for k, v in state.items() if k.startswith(KEPT)}
    dropped = sorted(k for k in state if not k.startswith(KEPT))
    if "backbone.model.cls_token" not in kept or "aggregator.score.3.weight" not in kept:
        sys.exit(f"{args.checkpoint}: no 'backbone.model.cls_token' or 'aggregator.score.3.weight': not a DINOv2 "
                 "SALAD checkpoint")
    if dropped:
        print(f"dropped {len(dropped)} tensors that are neither backbone nor aggregator: {', '.join(dropped[:8])}"
              + (" ..." if len(dropped) > 8 else ""))
    write_safetensors(args.output, kept, args.dtype, {"source": args.checkpoint, "format": "salad-ckpt"})
    agg = {k[len("aggregator."):]: v.shape for k, v in kept.items() if k.startswith("aggregator.")}
    print(f"aggregator: {agg['token_features.0.weight'][1]}-wide tokens, {agg['score.3.weight'][0]} clusters of "
          f"{agg['cluster_features.3.weight'][0]}, token {agg['token_features.2.weight'][0]}; descriptor "
          f"{agg['score.3.weight'][0] * agg['cluster_features.3.weight'][0] + agg['token_features.2.weight'][0]}")


if __name__ == "__main__":
    main()
