#!/usr/bin/env python3
"""Generate magist3r's VGGT-Omega parity vectors (data/vggt_omega/) with the reference implementation.

    git clone https://github.com/facebookresearch/vggt-omega /tmp/vggt_omega_ref   # commit 39a0cb8
    python3 scripts/make_vggt_omega_vectors.py --reference /tmp/vggt_omega_ref

The reference checkout is only imported (sys.path), never modified. Needs Python with torch,
torchvision (the reference's image loader uses its ToTensor), numpy and PIL; on Debian 12:
python3-torch python3-torchvision python3-numpy python3-pil (torch 1.13). torch 1.13 lacks
F.scaled_dot_product_attention (torch 2.0), which the reference attention calls; it is supplied
here as its definition, softmax(q k^T / sqrt(d)) v. torch.cuda.is_bf16_supported(), which the
reference's forward calls only to pick an autocast dtype for CUDA, raises on a CPU-only torch
1.13; it is replaced by `False` there (autocast for CUDA is off on a CPU anyway).

What it writes (see data/vggt_omega/README.md):
  parity/dev.json          the small configuration (the JSON that `magist3r vggt-omega --config`
                           reads: the reference constructors' argument names) and the cases
  parity/dev.safetensors   w.<state_dict name>: a small random VGGT-Omega with the released model's
                           structure, every parameter randomly perturbed; in.caseN.images and
                           out.caseN.*: the reference forward pass on two cases; rmsnorm.*: the
                           reference RMSNorm on random input (the released model has no RMSNorm;
                           `norm_layer: "rmsnorm"` selects it)
  preprocess/images/*.png  three synthetic inputs (one RGBA), the inputs of
  preprocess/<mode>_<res>_<i>.png
                           load_and_preprocess_images(images, mode, res)[i] * 255 for both modes at
                           416 and 512 (the values are exactly k / 255, so 8-bit PNG holds them)
  vggt_omega_1b_state_dict.tsv (with --tsv) every name and shape of the default VGGTOmega()

On a GPU (--device cuda, optionally --autocast bf16): the model is built, perturbed and calibrated
on the CPU exactly as without it (the w.* weights do not depend on the device), then it and the
inputs move to the device for the forward passes (the cases and the RMSNorm), whose outputs come
back as float32 (encoding_to_camera then runs on those on the CPU). Note that VGGTOmega.forward
itself runs its aggregator under torch.autocast("cuda", bfloat16 where supported, else float16):
on CUDA, --autocast none turns that off for the scope of the forward pass (float32_on_cuda: the
reference's files are not touched), so that every output is float32. Its heads turn autocast off with
torch.autocast("cuda", enabled=False); with --device cpu --autocast bf16 that turns the CPU
autocast off too (install_cpu_autocast_shims: else its DenseHead raises on bfloat16 outputs).
"""
import argparse
import contextlib
import json
import math
import os
import re
import struct
import sys
import warnings

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_device import (bench_record, forward_context, install_cpu_autocast_shims,  # noqa: E402
                              resolve_device, timed_runs, to_cpu, write_json)

# The small configuration, in the JSON layout magist3r reads (the reference constructors' argument
# names). Sizes shrink; every module type of the released model stays: the DINOv3-style patch
# embed (storage tokens, RoPE with "max" normalisation, K-masked qkv bias, layer scale), frame
# blocks with qk-norm and RoPE, global and register-only inter-frame blocks, uncached layers, the
# camera head (its trunk of 4 blocks with 16 heads is fixed by the reference) and the dense head.
CONFIG = {
    "patch_size": 16,
    "embed_dim": 32,
    "depth": 5,
    "num_heads": 2,
    "mlp_ratio": 4.0,
    "num_register_tokens": 5,
    "register_attention_block_indices": [1, 3],
    "cached_layer_indices": [0, 2, 3, 4],
    "patch_embed": {
        "img_size": 224,
        "depth": 2,
        "num_heads": 2,
        "ffn_ratio": 4.0,
        "n_storage_tokens": 4,
        "layerscale_init": 1.0e-5,
        "norm_layer": "layernormbf16",
        "pos_embed_rope_base": 100.0,
        "pos_embed_rope_normalize_coords": "max",
        "pos_embed_rope_dtype": "fp32",
        "mask_k_bias": True,
    },
    "camera_head": {},
    "dense_head": {
        "features": 16,
        "out_channels": [8, 16, 32, 32],
        "intermediate_layer_idx": [0, 2, 3, 4],
    },
}
CASES = [  # name, frames S, height, width (multiples of the patch size)
    ("case0", 3, 48, 80),  # non-square (3x5 patches)
    ("case1", 2, 64, 64),  # square (4x4)
]
WEIGHT_GAIN = 1.4  # random part of every weight matrix: WEIGHT_GAIN / sqrt(fan_in)
# name, width, height, RGBA: a plain frame, a wide one (centre-cropped to aspect 0.5) and a tall
# RGBA one (composited on white, centre-cropped to aspect 2).
PREPROCESS_IMAGES = [("frame0.png", 640, 480, False), ("wide.png", 600, 200, False), ("tall.png", 200, 460, True)]
PREPROCESS = [("balanced", 416), ("max_size", 416), ("balanced", 512), ("max_size", 512)]


def install_shims():
    if not hasattr(F, "scaled_dot_product_attention"):

        def scaled_dot_product_attention(q, k, v, attn_mask=None, dropout_p=0.0, is_causal=False):
            assert attn_mask is None and dropout_p == 0.0 and not is_causal
            attn = (q * q.shape[-1] ** -0.5) @ k.transpose(-2, -1)
            return attn.softmax(dim=-1) @ v

        F.scaled_dot_product_attention = scaled_dot_product_attention
    if not torch.cuda.is_available():
        torch.cuda.is_bf16_supported = lambda *a, **k: False
    warnings.filterwarnings("ignore", message=".*CUDA is not available.*")
    warnings.filterwarnings("ignore", message=".*device_type of 'cuda'.*")


def patch_embed_args(c):
    """The DinoVisionTransformer arguments of Aggregator's _build_patch_embed, with `c` applied."""
    args = dict(img_size=224, patch_size=c["patch_size"], in_chans=3, pos_embed_rope_base=100,
                pos_embed_rope_normalize_coords="max", pos_embed_rope_dtype="fp32", embed_dim=c["embed_dim"],
                depth=24, num_heads=16, ffn_ratio=4, qkv_bias=True, drop_path_rate=0.0, layerscale_init=1.0e-5,
                norm_layer="layernormbf16", ffn_layer="mlp", ffn_bias=True, proj_bias=True, n_storage_tokens=4,
                mask_k_bias=True)
    args.update(c.get("patch_embed", {}))
    return args


def build_model(c):
    """The reference VGGTOmega module tree with the sizes of `c` (VGGTOmega.__init__ fixes the 1B sizes)."""
    import vggt_omega.models.aggregator as aggregator_module
    from vggt_omega.models.aggregator import Aggregator
    from vggt_omega.models.heads import CameraHead, DenseHead
    from vggt_omega.models.layers.vision_transformer import DinoVisionTransformer
    from vggt_omega.models.vggt_omega import VGGTOmega

    def small_patch_embed(patch_size, embed_dim):
        model = DinoVisionTransformer(**patch_embed_args(c))
        model.init_weights()
        return model

    original = aggregator_module._build_patch_embed
    aggregator_module._build_patch_embed = small_patch_embed
    try:
        agg = Aggregator(patch_size=c["patch_size"], embed_dim=c["embed_dim"], depth=c["depth"],
                         num_heads=c["num_heads"], mlp_ratio=c["mlp_ratio"],
                         num_register_tokens=c["num_register_tokens"],
                         register_attention_block_indices=c["register_attention_block_indices"],
                         cached_layer_indices=tuple(c["cached_layer_indices"]))
    finally:
        aggregator_module._build_patch_embed = original
    model = VGGTOmega.__new__(VGGTOmega)  # VGGTOmega.forward on this module tree
    nn.Module.__init__(model)
    model.aggregator = agg
    model.camera_head = CameraHead(dim_in=2 * c["embed_dim"])
    model.dense_head = DenseHead(dim_in=2 * c["embed_dim"], patch_size=c["patch_size"], **c["dense_head"])
    model.text_alignment_head = None
    return model


def perturb(model, gen):
    """Every parameter gets a random value away from its initialisation; buffers as initialised,
    except the K-masked bias masks, which the aggregator and camera head leave NaN until a
    checkpoint is loaded: they get the pattern of the patch embed's init (1, 0 on the K third, 1)."""
    with torch.no_grad():
        for name, p in model.named_parameters():
            r = torch.randn(p.shape, generator=gen)
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "gamma":  # layer scale (init 1e-5)
                p.copy_(0.2 + 0.2 * torch.rand(p.shape, generator=gen))
            elif p.dim() == 1 and leaf == "weight":  # LayerNorm scales
                p.copy_(1 + 0.2 * r)
            elif leaf == "bias":
                p.add_(0.05 * r)
            elif name.endswith(("camera_token", "register_token", "cls_token", "mask_token", "storage_tokens")):
                p.copy_(0.5 * r)
            else:  # weights: keep the fan-in scale of the initialisation, change every value
                fan_in = p[0].numel() if p.dim() > 1 else p.numel()
                p.mul_(0.5).add_(r * (WEIGHT_GAIN / math.sqrt(fan_in)))
        for name, b in model.named_buffers():
            if name.endswith("bias_mask"):
                o = b.numel()
                b.fill_(1)
                b[o // 3: 2 * o // 3] = 0
        # The field of view goes through ReLU + 0.01: keep it positive (about 0.6 to 1.2 rad) so that
        # the intrinsics stay finite.
        last = model.camera_head.camera_branch[2]
        last.weight.mul_(0.3)
        last.weight[7:9] *= 0.1
        last.bias[7:9] = 0.6 + 0.6 * torch.rand(2, generator=gen)


def calibrate_dense_head(model, images, gen):
    """Scales proj and proj_conf of the dense head so that their raw outputs (before exp) have a
    standard deviation of about 0.5 on `images` and a small random mean: values in a useful range."""
    with torch.no_grad():
        for conv in (model.dense_head.proj, model.dense_head.proj_conf):
            seen = []
            hook = conv.register_forward_hook(lambda m, i, o: seen.append(o))
            model(images)
            hook.remove()
            raw = torch.cat([s.flatten() for s in seen])
            factor = 0.5 / raw.std().item()
            conv.weight.mul_(factor)
            mean = raw.mean().item() * factor
            conv.bias.mul_(factor).sub_(mean).add_(0.2 * torch.randn(conv.bias.shape, generator=gen))


def synthetic_frame(width, height, seed, rgba):
    """An RGB(A) frame with gradients, edges, a fine checker and a noisy patch."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    u, v = x / width, y / height
    img = np.stack([200 * u + 30, 180 * v + 40, 120 + 100 * np.sin(6 * u + 4 * v + seed)], axis=-1)
    for _ in range(6):  # discs and boxes with hard edges
        cx, cy, r = rng.uniform(0, width), rng.uniform(0, height), rng.uniform(0.04, 0.15) * max(width, height)
        color = rng.uniform(0, 255, 3)
        mask = (x - cx) ** 2 + (y - cy) ** 2 < r * r if rng.random() < 0.5 else \
            (abs(x - cx) < r) & (abs(y - cy) < 0.6 * r)
        img[mask] = color
    stripes = (np.floor(x / 3) + np.floor(y / 2)) % 2 == 0  # fine checker: aliasing-prone
    region = (u > 0.05) & (u < 0.3) & (v > 0.6) & (v < 0.95)
    img[region & stripes] = 250
    img[region & ~stripes] = 10
    noisy = (u > 0.7) & (u < 0.8) & (v > 0.1) & (v < 0.2)
    img[noisy] += rng.normal(0, 40, (int(noisy.sum()), 3))
    img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if not rgba:
        return Image.fromarray(img, "RGB")
    alpha = np.clip(np.rint(255 * (0.5 + 0.5 * np.cos(5 * u) * np.sin(3 * v + 1))), 0, 255).astype(np.uint8)
    alpha[: height // 8] = 255
    alpha[height // 8: height // 4] = 0
    return Image.fromarray(np.dstack([img, alpha]), "RGBA")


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


def write_state_dict_tsv(path):
    """Every name and shape of the released default VGGTOmega(). Built with the parameter
    initialisers disabled (4.4 GB of float32 is allocated but never written)."""
    from vggt_omega.models.vggt_omega import VGGTOmega

    saved = {}
    for fn in ("trunc_normal_", "normal_", "uniform_", "zeros_", "constant_", "kaiming_uniform_", "ones_"):
        saved[fn] = getattr(nn.init, fn)
        setattr(nn.init, fn, lambda t, *a, **k: t)
    resets = [nn.Linear, nn.Conv2d, nn.ConvTranspose2d]
    saved_resets = {cls: cls.reset_parameters for cls in resets}
    for cls in resets:
        cls.reset_parameters = lambda self: None
    try:
        model = VGGTOmega()
    finally:
        for fn, f in saved.items():
            setattr(nn.init, fn, f)
        for cls, f in saved_resets.items():
            cls.reset_parameters = f
    state = model.state_dict()
    n = sum(v.numel() for v in state.values())
    with open(path, "w") as f:
        f.write("# VGGTOmega() of facebookresearch/vggt-omega (commit 39a0cb8): state_dict names and shapes;\n")
        f.write(f"# {len(state)} tensors, {n} values (parameters and persistent buffers: bias_mask, periods).\n")
        for name, t in state.items():
            f.write(f"{name}\t{tuple(t.shape)}\n")
    print(f"{path}: {len(state)} tensors, {n} values")
    return set(state)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", required=True, help="checkout of facebookresearch/vggt-omega")
    here = os.path.dirname(os.path.abspath(__file__))
    parser.add_argument("--out", default=os.path.join(here, "..", "data", "vggt_omega"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tsv", action="store_true", help="also write vggt_omega_1b_state_dict.tsv "
                                                           "(builds the full model: about 5 GB of memory)")
    parser.add_argument("--device", default="cpu",
                        help="where the forward passes run (cpu, cuda, cuda:N); the model is built, perturbed and "
                             "calibrated on the CPU whatever the device, the outputs come back as float32")
    parser.add_argument("--autocast", choices=("none", "bf16"), default="none",
                        help="bf16: the forward passes under torch.autocast(<device type>, dtype=torch.bfloat16)")
    args = parser.parse_args()
    device = resolve_device(args.device)
    if device.type == "cuda":
        print("note: VGGTOmega.forward runs its aggregator under torch.autocast('cuda') (bfloat16 where "
              "supported); --autocast none turns that off for the vectors (float32_on_cuda)", file=sys.stderr)
    if device.type == "cpu" and args.autocast == "bf16":
        install_cpu_autocast_shims()

    sys.path.insert(0, os.path.abspath(args.reference))
    install_shims()
    from vggt_omega.models.layers import RMSNorm
    from vggt_omega.utils.load_fn import load_and_preprocess_images
    from vggt_omega.utils.pose_enc import encoding_to_camera

    parity_dir = os.path.join(args.out, "parity")
    os.makedirs(parity_dir, exist_ok=True)
    tsv = os.path.join(args.out, "vggt_omega_1b_state_dict.tsv")
    if args.tsv:
        write_state_dict_tsv(tsv)

    torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    model = build_model(CONFIG)
    perturb(model, gen)
    model.eval()
    calibrate_dense_head(model, torch.rand((2, 3, 48, 64), generator=gen), gen)

    # The names must be those of the released checkpoint (sizes differ).
    if os.path.exists(tsv):
        with open(tsv) as f:
            released = {line.split("\t")[0] for line in f if line.strip() and not line.startswith("#")}
        extra = sorted(set(model.state_dict()) - released)
        if extra:
            sys.exit(f"names not in the released state_dict: {extra[:5]}")
        kind = lambda n: re.sub(r"\.\d+\.", ".#.", n)  # noqa: E731
        lacking = sorted({kind(n) for n in released} - {kind(n) for n in model.state_dict()})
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
                tokens, patch_start = model.aggregator(x[None])
            pred = {k: to_cpu(v) for k, v in pred.items()}
            tokens = [to_cpu(t) for t in tokens]
            final = tokens[-1][0]
            tensors[f"in.{name}.images"] = images
            p = f"out.{name}."
            tensors[p + "pose_enc"] = pred["pose_enc"][0]
            tensors[p + "depth"] = pred["depth"][0]
            tensors[p + "depth_conf"] = pred["depth_conf"][0]
            tensors[p + "camera_and_register_tokens"] = pred["camera_and_register_tokens"][0]
            tensors[p + "patch_tokens"] = final[:, patch_start:].contiguous()
            extrinsic, intrinsic = encoding_to_camera(pred["pose_enc"], (h, w))
            tensors[p + "extrinsic"] = extrinsic[0]
            tensors[p + "intrinsic"] = intrinsic[0]
            for k, layer in enumerate(tokens):
                if layer is not None:
                    tensors[p + f"aggregator_layer{k}"] = layer[0]
            inputs.append({"name": name, "S": s, "H": h, "W": w, "patch_token_start": patch_start})
            print(f"{name}: S={s} {h}x{w}")
            for key in ("depth", "depth_conf", "pose_enc", "patch_tokens"):
                t = tensors[p + key]
                print(f"  {key:18s} min {t.min():9.4g} max {t.max():9.4g} std {t.std():9.4g}")
        # RMSNorm (norm_layer "rmsnorm" of the patch embed; not in the released model).
        rms = RMSNorm(24)
        rms.weight.copy_(1 + 0.2 * torch.randn(24, generator=gen))
        x = 3 * torch.randn((5, 24), generator=gen) + 0.5
        tensors["rmsnorm.x"] = x
        tensors["rmsnorm.weight"] = rms.weight.detach().clone()
        rms.to(device)
        with forward_context(device, args.autocast):
            tensors["rmsnorm.out"] = to_cpu(rms(x.to(device)))

    pre_dir = os.path.join(args.out, "preprocess")
    image_dir = os.path.join(pre_dir, "images")
    os.makedirs(image_dir, exist_ok=True)
    paths = []
    for i, (file, w, h, rgba) in enumerate(PREPROCESS_IMAGES):
        paths.append(os.path.join(image_dir, file))
        synthetic_frame(w, h, seed=args.seed + 10 + i, rgba=rgba).save(paths[-1], optimize=True)
    preprocess = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Found images with different shapes": the padding is wanted
        for mode, res in PREPROCESS:
            batch = load_and_preprocess_images(paths, mode=mode, image_resolution=res)
            u8 = torch.round(batch * 255).to(torch.uint8)
            assert torch.equal(u8.float() / 255, batch), "preprocessed values are not k / 255"
            key = f"{mode}_{res}"
            single = [list(load_and_preprocess_images([pth], mode=mode, image_resolution=res).shape[-2:])
                      for pth in paths]
            preprocess[key] = {"mode": mode, "resolution": res, "shape": list(batch.shape), "files": [],
                               "frame_shapes": single}
            for i, frame in enumerate(u8):
                file = f"{key}_{i}.png"
                Image.fromarray(frame.permute(1, 2, 0).numpy(), "RGB").save(os.path.join(pre_dir, file),
                                                                            optimize=True)
                preprocess[key]["files"].append(file)
            print(f"preprocess {key}: {list(batch.shape)}, frames {single}")

    doc = {
        "case": "dev",
        "seed": args.seed,
        "config": CONFIG,
        "notes": "Generated by scripts/make_vggt_omega_vectors.py from the reference VGGT-Omega "
                 "(facebookresearch/vggt-omega, commit 39a0cb8): small patch embed (DinoVisionTransformer, "
                 "4 storage tokens, RoPE max), aggregator with frame blocks (qk-norm, RoPE), global and "
                 "register inter-frame blocks and uncached layers, camera head, dense head; every parameter "
                 "randomly perturbed. Images in [0,1], normalisation inside the model.",
        "num_parameters": n_params,
        "inputs": inputs,
    }
    with open(os.path.join(parity_dir, "dev.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    pre_doc = {"images": [f for f, _, _, _ in PREPROCESS_IMAGES], "cases": preprocess,
               "notes": "load_and_preprocess_images(images, mode, image_resolution)[i] * 255 as "
                        "<mode>_<resolution>_<i>.png; frame_shapes: each image alone (no padding)."}
    with open(os.path.join(pre_dir, "preprocess.json"), "w") as f:
        json.dump(pre_doc, f, indent=1)
        f.write("\n")
    path = os.path.join(parity_dir, "dev.safetensors")
    write_safetensors(path, tensors, {"json": json.dumps(doc)})
    print(f"{path}: {len(tensors)} tensors, {n_params} weights, {os.path.getsize(path)} bytes")


if __name__ == "__main__":
    main()
