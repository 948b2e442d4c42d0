"""Procedural textures ("prints") for the catalogue's objects, painted into the atlas layout of `meshes`.

No image assets are shipped: each YCB class gets a recognisable print drawn with OpenCV (the crackers box's
lettering and crackers, the chips can's face, the coffee can's gold band, ...), dominated by the class's stated
colour so that HSV colour detection calls it right, while two classes of the same shape differ in pattern (the
label MLP sees a 32×32 crop, so the patterns are bold). Painting is deterministic: same kind, same pixels.
Images are RGB uint8; `texture_file` writes them as PNG into the cache for `pybullet.loadTexture`.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from lpmtool.paths import cache_dir
from lpmtool.world import meshes
from lpmtool.world.catalogue import Kind, catalogue

TEXTURE_VERSION = "6"
ATLAS = 512  # round shapes: 512×512; boxes: 3 × 2 cells of CELL px
CELL = 256

RGB = tuple[int, int, int]
FONT = cv2.FONT_HERSHEY_DUPLEX
BOLD = cv2.FONT_HERSHEY_TRIPLEX


def _canvas(h: int, w: int, rgb: RGB) -> np.ndarray:
    img = np.empty((h, w, 3), np.uint8)
    img[:] = rgb
    return img


def _text(img: np.ndarray, text: str, centre: tuple[float, float], height: float, rgb: RGB,
          outline: RGB | None = None, font: int = BOLD, thickness: float = 0.12) -> None:
    """Draw `text` centred at (x, y) (fractions of the image) with glyph height `height` (fraction of H)."""
    h, w = img.shape[:2]
    base = cv2.getTextSize(text, font, 1.0, 1)[0]
    scale = height * h / max(base[1], 1)
    scale = min(scale, 0.92 * w / max(base[0], 1))
    th = max(1, int(round(thickness * scale * base[1] * 0.5)))
    size = cv2.getTextSize(text, font, scale, th)[0]
    org = (int(centre[0] * w - size[0] / 2), int(centre[1] * h + size[1] / 2))
    if outline is not None:
        cv2.putText(img, text, org, font, scale, outline, th + max(2, th), cv2.LINE_AA)
    cv2.putText(img, text, org, font, scale, rgb, th, cv2.LINE_AA)


def _box_atlas(kind: Kind, size: np.ndarray, painter: Callable[[int, int, int], np.ndarray]) -> np.ndarray:
    """Assemble a box atlas; `painter(face, w, h)` paints one face at its physical aspect."""
    cols, rows = meshes.BOX_GRID
    atlas = np.zeros((rows * CELL, cols * CELL, 3), np.uint8)
    for k, (_normal, right, up) in enumerate(meshes.BOX_FACES):
        width = abs(np.dot(right, size))
        height = abs(np.dot(up, size))
        px_w = max(16, int(round(400 * width / max(width, height))))
        px_h = max(16, int(round(400 * height / max(width, height))))
        face = painter(k, px_w, px_h)
        col, row = k % cols, k // cols
        atlas[row * CELL:(row + 1) * CELL, col * CELL:(col + 1) * CELL] = cv2.resize(
            face, (CELL, CELL), interpolation=cv2.INTER_AREA)
    return atlas


def _round_atlas(side: np.ndarray, top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
    """Round-shape atlas: side band over the top 3/4, top and bottom caps in the bottom-left squares."""
    atlas = np.zeros((ATLAS, ATLAS, 3), np.uint8)
    band = int(ATLAS * (1 - meshes.SIDE_V[0]))
    atlas[:band] = cv2.resize(side, (ATLAS, band), interpolation=cv2.INTER_AREA)
    q = ATLAS // 4
    # Cap squares: column ↔ +x, image up ↔ +y (see meshes); rows counted from the atlas bottom.
    atlas[ATLAS - q:, 0:q] = cv2.resize(top, (q, q), interpolation=cv2.INTER_AREA)
    atlas[ATLAS - q:, q:2 * q] = cv2.resize(bottom, (q, q), interpolation=cv2.INTER_AREA)
    return atlas


def _disc(rgb: RGB, ring: RGB | None = None, background: RGB | None = None) -> np.ndarray:
    img = _canvas(128, 128, background or rgb)
    cv2.circle(img, (64, 64), 63, rgb, -1, cv2.LINE_AA)
    if ring is not None:
        cv2.circle(img, (64, 64), 50, ring, 6, cv2.LINE_AA)
    return img


# --------------------------------------------------------------------------------------------- painters


def _crackers_box(kind: Kind, rgb: RGB) -> np.ndarray:
    yellow, orange, white, dark = (250, 215, 40), (235, 150, 45), (250, 250, 245), (110, 10, 10)

    def face(k: int, w: int, h: int) -> np.ndarray:
        img = _canvas(h, w, rgb)
        if k in (0, 5):  # big faces: the front print
            cv2.rectangle(img, (0, 0), (w, int(0.16 * h)), yellow, -1)
            _text(img, "Cheez-It", (0.42, 0.36), 0.26, white, outline=dark)
            _text(img, "ORIGINAL", (0.5, 0.08), 0.1, dark, font=FONT)
            for i in range(4):  # a row of square crackers with their hole
                for j in range(2):
                    x0, y0 = int((0.1 + 0.2 * i) * w), int((0.58 + 0.19 * j) * h)
                    s = int(0.15 * min(w, h) * 1.2)
                    cv2.rectangle(img, (x0, y0), (x0 + s, y0 + s), orange, -1)
                    cv2.circle(img, (x0 + s // 2, y0 + s // 2), max(2, s // 10), dark, -1)
            cv2.circle(img, (int(0.88 * w), int(0.35 * h)), int(0.1 * min(w, h) + 4), yellow, -1)
        else:  # narrow sides: a yellow stripe and a small logo
            cv2.rectangle(img, (0, int(0.7 * h)), (w, int(0.85 * h)), yellow, -1)
            _text(img, "Cheez-It", (0.5, 0.38), 0.3, white, outline=dark)
        return img

    return _box_atlas(kind, np.asarray(kind.size), face)


def _pudding_box(kind: Kind, rgb: RGB) -> np.ndarray:
    brown, red, white, cream = (105, 50, 20), (200, 20, 30), (250, 250, 245), (245, 225, 190)

    def face(k: int, w: int, h: int) -> np.ndarray:
        img = _canvas(h, w, rgb)
        if k in (0, 5):
            cv2.ellipse(img, (int(0.3 * w), int(0.28 * h)), (int(0.27 * w), int(0.17 * h)), -8, 0, 360, red, -1)
            _text(img, "JELL-O", (0.3, 0.28), 0.17, white, font=BOLD)
            cv2.ellipse(img, (int(0.72 * w), int(0.7 * h)), (int(0.22 * w), int(0.2 * h)), 0, 0, 180, cream, -1)
            cv2.ellipse(img, (int(0.72 * w), int(0.7 * h)), (int(0.22 * w), int(0.07 * h)), 0, 0, 360, brown, -1)
            _text(img, "pudding", (0.3, 0.72), 0.13, brown, font=FONT)
            for i in range(5):  # stripes of the lower panel
                y = int((0.86 + 0.03 * i) * h)
                cv2.line(img, (0, y), (int(0.45 * w), y), cream, 2)
        else:
            cv2.rectangle(img, (0, 0), (w, int(0.3 * h)), brown, -1)
            _text(img, "JELL-O", (0.5, 0.62), 0.4, white, outline=red)
        return img

    return _box_atlas(kind, np.asarray(kind.size), face)


def _sugar_packet(kind: Kind, rgb: RGB) -> np.ndarray:
    blue, white, red = (20, 40, 170), (250, 250, 250), (200, 30, 30)

    def face(k: int, w: int, h: int) -> np.ndarray:
        img = _canvas(h, w, rgb)
        if k in (0, 5):
            cv2.ellipse(img, (w // 2, int(0.42 * h)), (int(0.36 * w), int(0.22 * h)), 0, 0, 360, white, -1)
            _text(img, "Domino", (0.5, 0.42), 0.2, blue, font=BOLD)
            _text(img, "PURE CANE SUGAR", (0.5, 0.78), 0.09, blue, font=FONT)
            cv2.rectangle(img, (0, int(0.9 * h)), (w, h), red, -1)
            for i in range(6):  # sugar-cube dots
                cv2.circle(img, (int((0.08 + 0.17 * i) * w), int(0.12 * h)), max(2, h // 30), white, -1)
        else:
            _text(img, "Domino", (0.5, 0.5), 0.45, blue)
        return img

    return _box_atlas(kind, np.asarray(kind.size), face)


def _chips_can(kind: Kind, rgb: RGB) -> np.ndarray:
    side = _canvas(384, 1024, rgb)
    skin, black, white, hair = (250, 215, 160), (20, 20, 20), (250, 250, 245), (120, 60, 20)
    cv2.rectangle(side, (0, 0), (1024, 26), white, -1)
    cv2.rectangle(side, (0, 358), (1024, 384), white, -1)
    for cx in (256, 768):  # two copies of the moustached face, one on each half
        cv2.ellipse(side, (cx, 110), (80, 70), 0, 180, 360, hair, -1)
        cv2.circle(side, (cx, 130), 62, skin, -1)
        cv2.ellipse(side, (cx - 24, 150), (26, 12), 15, 0, 360, black, -1)
        cv2.ellipse(side, (cx + 24, 150), (26, 12), -15, 0, 360, black, -1)
        cv2.circle(side, (cx - 20, 115), 6, black, -1)
        cv2.circle(side, (cx + 20, 115), 6, black, -1)
        cv2.rectangle(side, (cx - 130, 215), (cx + 130, 275), white, -1)
        sub = side[215:275, cx - 130:cx + 130]
        _text(sub, "Pringles", (0.5, 0.5), 0.6, rgb)
        _text(side[290:340, cx - 120:cx + 120], "ORIGINAL", (0.5, 0.5), 0.6, white, font=FONT)
    return _round_atlas(side, _disc(rgb, ring=white), _disc((170, 170, 175)))


def _master_chef_can(kind: Kind, rgb: RGB) -> np.ndarray:
    side = _canvas(384, 1024, rgb)
    gold, white, navy, red = (235, 190, 60), (245, 245, 245), (15, 25, 90), (200, 30, 30)
    cv2.rectangle(side, (0, 150), (1024, 240), gold, -1)
    cv2.rectangle(side, (0, 0), (1024, 18), (170, 170, 175), -1)
    cv2.rectangle(side, (0, 366), (1024, 384), (170, 170, 175), -1)
    for cx in (256, 768):
        _text(side[150:240, cx - 230:cx + 230], "MASTER CHEF", (0.5, 0.5), 0.5, navy)
        cv2.ellipse(side, (cx, 85), (70, 40), 0, 0, 360, white, -1)
        cv2.ellipse(side, (cx, 85), (62, 32), 0, 0, 360, red, -1)
        _text(side[60:110, cx - 60:cx + 60], "COFFEE", (0.5, 0.5), 0.5, white, font=FONT)
        for i in range(3):
            cv2.line(side, (cx - 150, 275 + 25 * i), (cx + 150, 275 + 25 * i), white, 4)
    # The YCB can's plastic lid is blue too: seen from the head camera the lid is most of the object.
    lid = _disc((40, 80, 200), ring=(120, 150, 225))
    return _round_atlas(side, lid, _disc((175, 175, 180)))


def _bottle_side(kind: Kind, body: RGB, cap: RGB) -> np.ndarray:
    side = _canvas(384, 1024, body)
    cap_from = float(kind.params.get("cap_from", 1.0))
    side[: int(round((1 - cap_from) * 384))] = cap
    return side


def _bleach_cleanser(kind: Kind, rgb: RGB) -> np.ndarray:
    cap = tuple(kind.params["cap_rgb"])
    side = _bottle_side(kind, rgb, cap)
    orange, blue, green = (240, 120, 20), (30, 80, 200), (40, 150, 60)
    for cx in (256, 768):  # the label: a blue panel with an orange splash, a third of each half
        cv2.rectangle(side, (cx - 90, 170), (cx + 90, 320), blue, -1)
        cv2.circle(side, (cx, 215), 38, orange, -1)
        _text(side[255:305, cx - 85:cx + 85], "Soft Scrub", (0.5, 0.5), 0.55, (250, 250, 250), font=FONT)
        cv2.ellipse(side, (cx + 60, 190), (18, 9), 30, 0, 360, green, -1)
    return _round_atlas(side, _disc(cap), _disc(rgb))


def _mustard_sauce_bottle(kind: Kind, rgb: RGB) -> np.ndarray:
    cap = tuple(kind.params["cap_rgb"])
    side = _bottle_side(kind, rgb, cap)
    side[: int(0.06 * 384)] = rgb  # the nozzle tip is yellow again
    red, white, blue = (215, 30, 25), (250, 250, 250), (30, 60, 190)
    for cx in (256, 768):  # a red pennant with the brand, over a yellow body
        pts = np.array([[cx - 150, 200], [cx + 150, 185], [cx + 150, 255], [cx - 150, 270]], np.int32)
        cv2.fillPoly(side, [pts], red)
        _text(side[195:262, cx - 140:cx + 140], "French's", (0.5, 0.5), 0.6, white)
        cv2.rectangle(side, (cx - 30, 290), (cx + 30, 320), blue, -1)
        cv2.line(side, (cx - 30, 305), (cx + 30, 305), white, 4)
    return _round_atlas(side, _disc(rgb, ring=cap), _disc(rgb))


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """Unit vertices (12) and face centres (20) of an icosahedron: pentagon and hexagon centres of a ball."""
    g = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g], [0, -1, -g],
                  [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    edge = np.min(np.linalg.norm(v[0] - v[1:], axis=1))
    faces = []
    for i in range(12):
        for j in range(i + 1, 12):
            for k in range(j + 1, 12):
                if all(abs(np.linalg.norm(v[a] - v[b]) - edge) < 1e-6 for a, b in ((i, j), (j, k), (i, k))):
                    faces.append((v[i] + v[j] + v[k]) / 3)
    f = np.array(faces)
    return v, f / np.linalg.norm(f, axis=1, keepdims=True)


def _soccer_ball(kind: Kind, rgb: RGB) -> np.ndarray:
    """Truncated-icosahedron print: black pentagons, grey seams, on the equirectangular side band."""
    h, w = 384, 768
    rows, cols = np.mgrid[0:h, 0:w]
    lon = 2 * np.pi * (cols + 0.5) / w
    z = 1 - 2 * (rows + 0.5) / h  # the band's v is the height fraction, i.e. z linear in row
    r = np.sqrt(np.clip(1 - z * z, 0, 1))
    d = np.stack([r * np.cos(lon), r * np.sin(lon), z], -1)
    vertices, centres = _icosahedron()
    all_centres = np.concatenate([vertices, centres])
    dots = d @ all_centres.T
    dots[..., :12] += 0.02  # grow the pentagons a little: bold patches survive the 32×32 crop
    order = np.sort(dots, axis=-1)
    pent = np.argmax(dots, axis=-1) < 12
    seam = (order[..., -1] - order[..., -2]) < 0.03
    side = _canvas(h, w, rgb)
    side[pent] = (20, 20, 20)
    side[seam & ~pent] = (90, 90, 90)
    return _round_atlas(side, _disc(rgb), _disc(rgb))


def _plain(kind: Kind, rgb: RGB) -> np.ndarray:
    """Gears, blocks, balls and cups: one flat colour (ABS plastic, rubber)."""
    return _canvas(64, 64, rgb) if kind.shape != "box" else _canvas(2 * 32, 3 * 32, rgb)


PAINTERS: dict[str, Callable[[Kind, RGB], np.ndarray]] = {
    "crackers_box": _crackers_box, "pudding_box": _pudding_box, "sugar_packet": _sugar_packet,
    "chips_can": _chips_can, "master_chef_can": _master_chef_can, "bleach_cleanser": _bleach_cleanser,
    "mustard_sauce_bottle": _mustard_sauce_bottle, "soccer_ball": _soccer_ball, "plain": _plain,
}


def paint(kind: Kind, color: str) -> np.ndarray:
    """The atlas image (RGB uint8) of `kind` in `color`."""
    return PAINTERS[kind.texture](kind, catalogue().palette[color])


def _intact(path: Path, digest_path: Path) -> str | None:
    """None when the PNG at `path` is the one its sidecar's SHA-256 names; else what is wrong."""
    try:
        recorded = digest_path.read_text(encoding="ascii").strip()
        data = path.read_bytes()
    except FileNotFoundError as exc:
        return f"{Path(exc.filename).name} is missing"
    except (OSError, UnicodeDecodeError) as exc:
        return f"unreadable ({type(exc).__name__})"
    if hashlib.sha256(data).hexdigest() != recorded:
        return "its content is not the PNG that was painted (SHA-256 differs)"
    return None


def texture_file(kind: Kind, color: str) -> Path:
    """A PNG of the atlas in the cache (painted once per catalogue and painter version).

    PyBullet renders an unreadable texture as none at all (one warning, no error), and the render cache would
    then keep the untextured render; so each PNG has a sidecar ``.sha256`` of its bytes, written with it, and
    is checked before use: a damaged or replaced PNG is painted again once with a one-line note; a folder in
    its place is a one-line `BadInput`."""
    from lpmtool.errors import BadInput

    key = hashlib.sha256(f"{catalogue().digest}/{TEXTURE_VERSION}/{kind.name}/{color}".encode()).hexdigest()[:12]
    path = cache_dir() / "textures" / f"{kind.name}-{color}-{key}.png"
    digest_path = path.with_name(path.name + ".sha256")
    for p in (path, digest_path):
        if p.is_dir():
            raise BadInput(f"{p}: a folder where a cached texture belongs; remove it")
    problem = _intact(path, digest_path)
    if problem is None:
        return path
    if digest_path.exists():  # (a PNG without one was written before the sidecars: painted again quietly)
        print(f"lpmtool: note: {path}: a damaged cached texture ({problem}); painting it again", file=sys.stderr)
    from lpmtool.atomic import atomic_write_files

    ok, png = cv2.imencode(".png", cv2.cvtColor(paint(kind, color), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise OSError(f"{path}: could not encode the texture")
    data = png.tobytes()
    atomic_write_files({path: data, digest_path: hashlib.sha256(data).hexdigest().encode() + b"\n"})
    problem = _intact(path, digest_path)
    if problem is not None:
        raise BadInput(f"{path}: the texture just written fails its check ({problem})")
    return path
