#!/usr/bin/env python3
"""Vectors for recon.py's load_frame (ZoranGong/magist3r d28279d8): data/magma/load_frame/.

    /usr/bin/python3 scripts/make_load_frame_vectors.py      # Debian 12: python3-pil python3-numpy

load_frame opens the image as RGB, crops the centre square (left = (W - s) // 2, top = (H - s) // 2),
resizes it with PIL.Image.Resampling.BICUBIC to the backbones' 416 and with LANCZOS to MAGMA's 224.
Importing recon.py needs torch, torchvision and trimesh, which this machine's Python lacks, so
this script makes those same Pillow calls (the resampling is Pillow's, not recon.py's own code).

Writes in_<i>.png (synthetic inputs: gradients, rectangles and a hashed texture, sizes chosen to
upsample and downsample), hr_<i>.png and lr_<i>.png (load_frame's two outputs, 8-bit as Pillow
returns them), and load_frame.json with the sizes and the Pillow version.
"""
import json
import os

import numpy as np
import PIL
import PIL.Image

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "magma", "load_frame")
HR, L2W = 416, 224
SIZES = [(480, 360), (200, 300), (840, 640)]


def synthetic(w, h, seed):
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.zeros((h, w, 3))
    img[..., 0] = 128 + 100 * np.sin(x / (7 + seed)) * np.cos(y / 11)
    img[..., 1] = 255 * x / max(1, w - 1)
    img[..., 2] = 255 * y / max(1, h - 1)
    for k in range(6):
        x0, y0 = (37 * (k + 1) * (seed + 3)) % w, (53 * (k + 2) * (seed + 1)) % h
        img[y0:y0 + h // 6, x0:x0 + w // 7] = [(40 * k) % 256, 255 - 30 * k, (90 + 25 * k) % 256]
    # a little texture (hash of the pixel), so resampling has detail to get wrong
    t = ((x * 73856093 + y * 19349663 + seed * 83492791) % 97) / 97.0 * 24 - 12
    img += t[..., None]
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def load_frame(img):
    W, H = img.size
    s = min(W, H)
    left, top = (W - s) // 2, (H - s) // 2
    img = img.crop((left, top, left + s, top + s))
    hr = img.resize((HR, HR), PIL.Image.Resampling.BICUBIC)
    lr = img.resize((L2W, L2W), PIL.Image.Resampling.LANCZOS)
    return hr, lr


def main():
    os.makedirs(OUT, exist_ok=True)
    cases = []
    for i, (w, h) in enumerate(SIZES):
        img = PIL.Image.fromarray(synthetic(w, h, i))
        img.save(os.path.join(OUT, f"in_{i}.png"))
        hr, lr = load_frame(PIL.Image.open(os.path.join(OUT, f"in_{i}.png")).convert("RGB"))
        hr.save(os.path.join(OUT, f"hr_{i}.png"))
        lr.save(os.path.join(OUT, f"lr_{i}.png"))
        cases.append({"input": f"in_{i}.png", "width": w, "height": h, "hr": f"hr_{i}.png", "lr": f"lr_{i}.png"})
    with open(os.path.join(OUT, "load_frame.json"), "w") as f:
        json.dump({"hr_res": HR, "l2w_res": L2W, "pillow": PIL.__version__, "cases": cases}, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
