#!/usr/bin/env python3
"""Generate magist3r's VGGT parity vectors (data/vggt/parity/) with the reference implementation.

    git clone https://github.com/facebookresearch/vggt /tmp/vggt_ref   # upstream commit 44b3afb
    python3 scripts/make_vggt_vectors.py --reference /tmp/vggt_ref --out data/vggt/parity

The reference checkout is only imported (sys.path), never modified. Needs Python with torch,
torchvision (the reference's image loader uses its ToTensor), numpy and PIL; on Debian 12:
python3-torch python3-torchvision python3-numpy python3-pil (torch 1.13). Neither
huggingface_hub nor einops is needed: the first is only a mixin base class of VGGT, the second is
only used by the track head, which is not built; both are replaced by empty stand-ins. torch 1.13
lacks F.scaled_dot_product_attention (torch 2.0), which the reference attention calls; it is
supplied here as its definition, softmax(q k^T / sqrt(d)) v.

What it writes (see data/vggt/README.md):
  dev.json           the small configuration (magist3r's VggtConfig fields) and the cases
  dev.safetensors    w.<state_dict name>: the weights of a small random VGGT with the released
                     model's structure (every state_dict name of the released model except the
                     track head, smaller sizes), every tensor randomly perturbed;
                     in.caseN.images, out.caseN.*: the reference forward pass on two cases.
  images/*.png       two synthetic frames (640x480 and 800x600), the inputs of
  preprocess/*.png   the reference image preprocessing (load_and_preprocess_images) of both frames in
                     crop and pad mode, frame by frame (the reference values are exactly k / 255,
                     so 8-bit PNG holds them without loss).

On a GPU (--device cuda, optionally --autocast bf16, as the reference's demos run): the model is
built, perturbed and calibrated on the CPU exactly as without it (the w.* weights do not depend on
the device), then it and the inputs move to the device for the forward passes, whose outputs come
back as float32 (the reference utilities, pose_encoding_to_extri_intri and
unproject_depth_map_to_point_map, then run on those on the CPU). The reference turns autocast off
for its heads with torch.cuda.amp.autocast(enabled=False); with --device cpu --autocast bf16 that
turns the CPU autocast off too (install_cpu_autocast_shims), so that the CPU path has the
precision of the CUDA one (bfloat16 matrix products in the aggregator, float32 heads).
"""
import argparse
import contextlib
import json
import math
import os
import re
import struct
import sys
import types
from functools import partial

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_device import (bench_record, forward_context, install_cpu_autocast_shims,  # noqa: E402
                              resolve_device, timed_runs, to_cpu, write_json)

# The small configuration. Sizes shrink; every module type of the released model stays:
# DINOv2 patch embed with registers (position embedding interpolated, here both up and down),
# alternating frame/global blocks with qk-norm and 2D RoPE, the camera head with its 4
# iterations, the depth head and the point head.
CONFIG = {
    "img_size": 56,  # position-embedding grid 4x4: case0 (3x5 patches) and case1 (5x5) interpolate it
    "patch_size": 14,
    "num_register_tokens": 4,
    "embed_dim": 32,
    "depth": 4,
    "num_heads": 2,
    "patch_embed": "dinov2_reg",
    "patch_embed_depth": 2,
    "patch_embed_num_heads": 2,
    "camera_trunk_depth": 2,
    "camera_num_heads": 4,
    "dpt_features": 16,
    "dpt_out_channels": [8, 16, 32, 32],
    "dpt_intermediate_layer_idx": [0, 1, 2, 3],
    "rope_freq": 100,
    "qk_norm": True,
    "enable_track": False,
}
CASES = [  # name, frames S, height, width (multiples of the patch size)
    ("case0", 3, 42, 70),  # non-square, odd patch grid (3x5)
    ("case1", 2, 70, 70),  # square (5x5)
]
WEIGHT_GAIN = 1.4  # random part of every weight matrix: WEIGHT_GAIN / sqrt(fan_in)
PREPROCESS_IMAGES = [("frame0.png", 640, 480), ("frame1.png", 800, 600)]


def install_stand_ins():
    """Empty stand-ins for modules the reference imports but the vectors do not use."""
    if "huggingface_hub" not in sys.modules:
        try:
            import huggingface_hub  # noqa: F401
        except ImportError:
            hub = types.ModuleType("huggingface_hub")
            hub.PyTorchModelHubMixin = type("PyTorchModelHubMixin", (), {})
            sys.modules["huggingface_hub"] = hub
    try:
        import einops  # noqa: F401
    except ImportError:
        ein = types.ModuleType("einops")

        def unavailable(*args, **kwargs):
            raise RuntimeError("einops is only used by the track head, which is not built")

        class Unavailable(nn.Module):
            def __init__(self, *args, **kwargs):
                unavailable()

        ein.rearrange = ein.repeat = ein.reduce = unavailable
        layers = types.ModuleType("einops.layers")
        layers_torch = types.ModuleType("einops.layers.torch")
        layers_torch.Rearrange = layers_torch.Reduce = Unavailable
        ein.layers, layers.torch = layers, layers_torch
        sys.modules.update({"einops": ein, "einops.layers": layers, "einops.layers.torch": layers_torch})
    if not hasattr(F, "scaled_dot_product_attention"):

        def scaled_dot_product_attention(q, k, v, attn_mask=None, dropout_p=0.0, is_causal=False):
            assert attn_mask is None and dropout_p == 0.0 and not is_causal
            attn = (q * q.shape[-1] ** -0.5) @ k.transpose(-2, -1)
            return attn.softmax(dim=-1) @ v

        F.scaled_dot_product_attention = scaled_dot_product_attention


def build_model(c):
    """The reference VGGT module tree with the sizes of `c` (VGGT.__init__ fixes the 1B sizes)."""
    from vggt.heads.camera_head import CameraHead
    from vggt.heads.dpt_head import DPTHead
    from vggt.layers.attention import MemEffAttention
    from vggt.layers.block import Block
    from vggt.layers.vision_transformer import DinoVisionTransformer
    from vggt.models.aggregator import Aggregator
    from vggt.models.vggt import VGGT

    dim = c["embed_dim"]
    # Aggregator with a cheap conv patch embed, replaced below by the small DINOv2 that
    # Aggregator.__build_patch_embed__ would build (vit_large with these sizes and arguments).
    agg = Aggregator(img_size=c["img_size"], patch_size=c["patch_size"], embed_dim=dim, depth=c["depth"],
                     num_heads=c["num_heads"], num_register_tokens=c["num_register_tokens"], patch_embed="conv",
                     qk_norm=c["qk_norm"], rope_freq=c["rope_freq"])
    agg.patch_embed = DinoVisionTransformer(
        img_size=c["img_size"], patch_size=c["patch_size"], embed_dim=dim, depth=c["patch_embed_depth"],
        num_heads=c["patch_embed_num_heads"], mlp_ratio=4, block_fn=partial(Block, attn_class=MemEffAttention),
        num_register_tokens=c["num_register_tokens"], interpolate_antialias=True, interpolate_offset=0.0,
        block_chunks=0, init_values=1.0)
    agg.patch_embed.mask_token.requires_grad_(False)

    model = VGGT.__new__(VGGT)  # VGGT.forward on this module tree
    nn.Module.__init__(model)
    model.aggregator = agg
    model.camera_head = CameraHead(dim_in=2 * dim, trunk_depth=c["camera_trunk_depth"],
                                   num_heads=c["camera_num_heads"])
    dpt = dict(dim_in=2 * dim, patch_size=c["patch_size"], features=c["dpt_features"],
               out_channels=c["dpt_out_channels"], intermediate_layer_idx=c["dpt_intermediate_layer_idx"])
    model.point_head = DPTHead(output_dim=4, activation="inv_log", conf_activation="expp1", **dpt)
    model.depth_head = DPTHead(output_dim=2, activation="exp", conf_activation="expp1", **dpt)
    model.track_head = None
    return model


def perturb(model, gen):
    """Every parameter gets a random value away from its initialisation."""
    with torch.no_grad():
        for name, p in model.named_parameters():
            r = torch.randn(p.shape, generator=gen)
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "gamma":  # layer scale (init 0.01 or 1)
                p.copy_(0.2 + 0.2 * torch.rand(p.shape, generator=gen))
            elif p.dim() == 1 and leaf == "weight":  # LayerNorm / norm scales
                p.copy_(1 + 0.2 * r)
            elif leaf == "bias":
                p.add_(0.05 * r)
            elif name.endswith(("camera_token", "register_token", "register_tokens", "cls_token", "mask_token",
                                "empty_pose_tokens")):
                p.copy_(0.5 * r)
            elif name.endswith("pos_embed"):
                p.copy_(0.2 * r)
            else:  # weights: keep the fan-in scale of the initialisation, change every value
                fan_in = p[0].numel() if p.dim() > 1 else p.numel()
                p.mul_(0.5).add_(r * (WEIGHT_GAIN / math.sqrt(fan_in)))
        # The field of view goes through a ReLU: keep it positive (about 0.6 to 1.2 rad) so that the
        # intrinsics stay finite.
        # It is the sum of 4 iteration deltas; their bias dominates it.
        fc2 = model.camera_head.pose_branch.fc2
        fc2.weight.mul_(0.3)
        fc2.weight[7:9] *= 0.1
        fc2.bias[7:9] = 0.15 + 0.15 * torch.rand(2, generator=gen)


def calibrate_heads(model, images, gen):
    """Scales the last convolution of the depth and point heads so that their raw outputs (before
    exp / inv_log) have a standard deviation of about 0.5 on `images`: values in a useful range."""
    with torch.no_grad():
        for head in (model.depth_head, model.point_head):
            seen = []
            hook = head.scratch.output_conv2.register_forward_hook(lambda m, i, o: seen.append(o))
            model(images)
            hook.remove()
            raw = seen[0]
            last = head.scratch.output_conv2[-1]
            factor = 0.5 / raw.std().item()
            last.weight.mul_(factor)
            # Centre too: the mean of every output channel moves to a small random value.
            mean = raw.mean(dim=(0, 2, 3)) * factor
            last.bias.mul_(factor).sub_(mean).add_(0.2 * torch.randn(mean.shape, generator=gen))


def synthetic_frame(width, height, seed):
    """A 640x480-like RGB frame with gradients, edges, fine stripes and a noisy patch."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    u, v = x / width, y / height
    img = np.stack([200 * u + 30, 180 * v + 40, 120 + 100 * np.sin(6 * u + 4 * v + seed)], axis=-1)
    for _ in range(6):  # discs and boxes with hard edges
        cx, cy, r = rng.uniform(0, width), rng.uniform(0, height), rng.uniform(0.04, 0.15) * width
        color = rng.uniform(0, 255, 3)
        mask = (x - cx) ** 2 + (y - cy) ** 2 < r * r if rng.random() < 0.5 else \
            (abs(x - cx) < r) & (abs(y - cy) < 0.6 * r)
        img[mask] = color
    stripes = (np.floor(x / 3) + np.floor(y / 2)) % 2 == 0  # fine checker: aliasing-prone
    region = (u > 0.05) & (u < 0.3) & (v > 0.6) & (v < 0.95)
    img[region & stripes] = 250
    img[region & ~stripes] = 10
    noisy = (u > 0.7) & (u < 0.9) & (v > 0.1) & (v < 0.3)
    img[noisy] += rng.normal(0, 40, (int(noisy.sum()), 3))
    return Image.fromarray(np.clip(np.rint(img), 0, 255).astype(np.uint8), "RGB")


def write_safetensors(path, tensors, metadata):
    """safetensors: 8-byte little-endian header length, JSON header, raw little-endian data."""
    header, blobs, offset = {}, [], 0
    for name, t in tensors.items():
        t = t.detach().cpu().contiguous()
        dtype = {torch.float32: "F32", torch.uint8: "U8"}[t.dtype]
        data = t.numpy().astype(t.numpy().dtype.newbyteorder("<")).tobytes()
        header[name] = {"dtype": dtype, "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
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


def bench(args, device):
    import resource
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, "..", "data", "vggt", "vggt_1b.json")) as f:
        config = json.load(f)["config"]
    with open(args.bench) as f:
        doc = json.load(f)
    config.update(doc.get("config", doc))
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = build_model(config).eval()
    n = sum(p.numel() for p in model.parameters())
    model.to(device)
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    images = torch.rand((args.frames, 3, args.height, args.width), generator=torch.Generator().manual_seed(0))
    images = images.to(device)

    def forward():
        with forward_context(device, args.autocast):
            return model(images)

    with torch.no_grad():
        times = timed_runs(forward, device, args.warmup, args.repeat,
                           lambda r, s, out: print(f"  run {r + 1}: {s:.2f} s"))
    best = min(times, default=float("inf"))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"reference VGGT (torch {torch.__version__}, {args.threads} threads, {n:,} parameters, {args.frames} x "
          f"{args.width}x{args.height}): best {best:.2f} s per window; peak RSS {peak:.0f} MiB")
    if args.json:
        write_json(args.json, bench_record("vggt", device, args.autocast, n, {
            "frames": args.frames, "height": args.height, "width": args.width}, args.warmup, times))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", required=True, help="checkout of the reference VGGT (facebookresearch/vggt)")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "data", "vggt", "parity"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bench", metavar="CONFIG_JSON",
                        help="only time the reference: a window of --frames random images of --width x --height "
                             "(518x392) through the configuration CONFIG_JSON (magist3r's VggtConfig fields over "
                             "the released VGGT-1B's; random weights), as `magist3r vggt-bench --config "
                             "CONFIG_JSON` does")
    parser.add_argument("--frames", type=int, default=2)
    parser.add_argument("--height", type=int, default=392, help="--bench: image height (a multiple of 14)")
    parser.add_argument("--width", type=int, default=518, help="--bench: image width (a multiple of 14)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--warmup", type=int, default=0, help="--bench: untimed forward passes before the timed ones")
    parser.add_argument("--json", metavar="FILE", help="--bench: also write the timings as one JSON object to FILE")
    parser.add_argument("--device", default="cpu",
                        help="where the forward passes run (cpu, cuda, cuda:N); the model is built, perturbed and "
                             "calibrated on the CPU whatever the device, the outputs come back as float32")
    parser.add_argument("--autocast", choices=("none", "bf16"), default="none",
                        help="bf16: the forward passes under torch.autocast(<device type>, dtype=torch.bfloat16)")
    args = parser.parse_args()
    if not args.bench and (args.json or args.warmup):
        parser.error("--json and --warmup need --bench")
    device = resolve_device(args.device)
    if device.type == "cpu" and args.autocast == "bf16":
        install_cpu_autocast_shims()

    sys.path.insert(0, os.path.abspath(args.reference))
    install_stand_ins()
    if args.bench:
        bench(args, device)
        return
    from vggt.utils.geometry import unproject_depth_map_to_point_map
    from vggt.utils.load_fn import load_and_preprocess_images
    from vggt.utils.pose_enc import pose_encoding_to_extri_intri

    torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    model = build_model(CONFIG)
    perturb(model, gen)
    model.eval()
    calibrate_heads(model, torch.rand((2, 3, 42, 56), generator=gen), gen)

    # The names must be those of the released checkpoint (sizes differ).
    tsv = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "vggt", "vggt_1b_state_dict.tsv")
    if os.path.exists(tsv):
        with open(tsv) as f:
            released = {line.split("\t")[0] for line in f if line.strip() and not line.startswith("#")}
        extra = sorted(set(model.state_dict()) - released)
        if extra:
            sys.exit(f"names not in the released state_dict: {extra[:5]}")
        # ... and every kind of tensor of the released model (block numbers aside) is there.
        kind = partial(re.sub, r"\.\d+\.", ".#.")
        lacking = sorted({kind(n) for n in released if not n.startswith("track_head.")} -
                         {kind(n) for n in model.state_dict()})
        if lacking:
            sys.exit(f"released tensors with no counterpart: {lacking[:5]}")

    tensors = {"w." + k: v.float() for k, v in sorted(model.state_dict().items())}
    n_params = sum(v.numel() for v in model.state_dict().values())
    model.to(device)  # after the weights are taken: they are those built on the CPU
    inputs = []
    with torch.no_grad():
        for name, s, h, w in CASES:
            images = torch.rand((s, 3, h, w), generator=gen)
            x = images.to(device)
            with forward_context(device, args.autocast):
                pred = model(x)
                tokens, patch_start_idx = model.aggregator(x[None])
            pred = {k: [to_cpu(t) for t in v] if isinstance(v, list) else to_cpu(v) for k, v in pred.items()}
            tokens = [to_cpu(t) for t in tokens]
            tensors[f"in.{name}.images"] = images
            p = f"out.{name}."
            tensors[p + "pose_enc"] = pred["pose_enc"][0]
            for i, enc in enumerate(pred["pose_enc_list"]):
                tensors[p + f"pose_enc_iter{i}"] = enc[0]
            for k, layer in enumerate(tokens):
                tensors[p + f"aggregator_layer{k}"] = layer[0]
            for key in ("depth", "depth_conf", "world_points", "world_points_conf"):
                tensors[p + key] = pred[key][0]
            extrinsic, intrinsic = pose_encoding_to_extri_intri(pred["pose_enc"], images.shape[-2:])
            tensors[p + "extrinsic"] = extrinsic[0]
            tensors[p + "intrinsic"] = intrinsic[0]
            points = unproject_depth_map_to_point_map(pred["depth"][0], extrinsic[0], intrinsic[0])
            tensors[p + "points_from_depth"] = torch.from_numpy(np.ascontiguousarray(points, dtype=np.float32))
            inputs.append({"name": name, "S": s, "H": h, "W": w, "patch_start_idx": patch_start_idx})
            print(f"{name}: S={s} {h}x{w}")
            for key in ("depth", "depth_conf", "world_points", "world_points_conf", "points_from_depth"):
                t = tensors[p + key]
                print(f"  {key:18s} min {t.min():9.4g} max {t.max():9.4g} std {t.std():9.4g}")
            for i, enc in enumerate(pred["pose_enc_list"]):
                print(f"  pose_enc_iter{i}", [[round(v, 2) for v in frame] for frame in enc[0].tolist()])

    image_dir = os.path.join(args.out, "images")
    os.makedirs(image_dir, exist_ok=True)
    paths = []
    for i, (file, w, h) in enumerate(PREPROCESS_IMAGES):
        paths.append(os.path.join(image_dir, file))
        synthetic_frame(w, h, seed=args.seed + 10 + i).save(paths[-1], optimize=True)
    preprocess_dir = os.path.join(args.out, "preprocess")
    os.makedirs(preprocess_dir, exist_ok=True)
    preprocess = {}
    for mode in ("crop", "pad"):
        batch = load_and_preprocess_images(paths, mode=mode)
        u8 = torch.round(batch * 255).to(torch.uint8)
        # ToTensor divides bytes by 255 and padding is 1.0: a PNG holds the values exactly.
        assert torch.equal(u8.float() / 255, batch), "preprocessed values are not k / 255"
        preprocess[mode] = {"shape": list(batch.shape), "files": []}
        for i, frame in enumerate(u8):
            file = f"{mode}_{i}.png"
            Image.fromarray(frame.permute(1, 2, 0).numpy(), "RGB").save(os.path.join(preprocess_dir, file),
                                                                        optimize=True)
            preprocess[mode]["files"].append("preprocess/" + file)

    doc = {
        "case": "dev",
        "seed": args.seed,
        "config": CONFIG,
        "notes": "Generated by scripts/make_vggt_vectors.py from the reference VGGT (facebookresearch/vggt): "
                 "small DINOv2-reg patch embed (interpolate_antialias=True, offset 0, init_values 1.0), aggregator "
                 "blocks with qk_norm and RoPE(100), camera head (4 iterations), depth head (exp/expp1), point head "
                 "(inv_log/expp1); every parameter randomly perturbed. Images in [0,1], normalisation inside the "
                 "model. preprocess/<mode>_<i>.png: load_and_preprocess_images(preprocess_images, mode)[i] * 255.",
        "num_parameters": n_params,
        "inputs": inputs,
        "preprocess_images": ["images/" + f for f, _, _ in PREPROCESS_IMAGES],
        "preprocess": preprocess,
    }
    with open(os.path.join(args.out, "dev.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    path = os.path.join(args.out, "dev.safetensors")
    write_safetensors(path, tensors, {"json": json.dumps(doc)})
    print(f"{path}: {len(tensors)} tensors, {n_params} weights, {os.path.getsize(path)} bytes")


if __name__ == "__main__":
    main()
