"""The composite renderer: 3-D view + tactile maps, and MP4 streaming."""

from __future__ import annotations

import itertools
import subprocess
from collections.abc import Iterator
from pathlib import Path

import imageio_ffmpeg
import matplotlib
import mujoco
import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.devices import COLUMNS, FULL_SCALE_FORCE_N, ROWS, TactileFrame
from dexskill.hands import HOME_POSE, Finger
from dexskill.hands.allegro_mjcf import hand_mjcf
from dexskill.sim.renderer import CameraView, SceneRenderer
from dexskill.sim.tactile_maps import (
    BARYCENTRE_COLOUR,
    MACRO_BLOCK_PX,
    NO_DATA_COLOUR,
    SATURATION_COLOUR,
    CompositeLayout,
    force_colours,
)
from dexskill.sim.video import VideoWriter

SCENE = """
<mujoco>
  <visual><quality shadowsize="0"/></visual>
  <worldbody>
    <light pos="0 0 1" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="1 1 0.1" rgba="0.6 0.6 0.6 1"/>
    <body name="box" pos="0 0 0.05">
      <freejoint/>
      <geom type="box" size="0.05 0.05 0.05" rgba="1 0 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""
VIEW = CameraView(lookat=(0.0, 0.0, 0.05), distance_m=0.6, azimuth_deg=135.0, elevation_deg=-30.0)
W, H = 320, 240
INDEX, MIDDLE, RING, THUMB = range(4)
LIT = (5, 1)  # (row, column) of the brightest texel on the index pad
SATURATED = (2, 0)  # the thumb's full-scale texel


@pytest.fixture
def scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@pytest.fixture
def renderer(scene: tuple[mujoco.MjModel, mujoco.MjData]) -> Iterator[SceneRenderer]:
    with SceneRenderer(scene[0], width=W, height=H, view=VIEW) as r:
        yield r


def tactile_frames() -> list[TactileFrame | None]:
    index = np.zeros((ROWS, COLUMNS))
    index[5:7, 1:3] = 0.4
    index[LIT] = 1.0
    thumb = np.zeros((ROWS, COLUMNS))
    thumb[SATURATED] = 2.0 * FULL_SCALE_FORCE_N
    return [TactileFrame.from_forces(index), TactileFrame.zeros(), None, TactileFrame.from_forces(thumb)]


def pixel(image: np.ndarray, xy: tuple[float, float]) -> np.ndarray:
    return image[round(xy[1]), round(xy[0])].astype(int)


def test_composite_shape_and_even_macro_block_size(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    image = renderer.render(scene[1], tactile_frames(), caption="t = 1.23 s")
    lay = renderer.layout
    assert image.dtype == np.uint8
    assert image.shape == (lay.height, lay.width, 3)
    assert image.shape[0] % MACRO_BLOCK_PX == 0 and image.shape[1] % MACRO_BLOCK_PX == 0
    assert image.shape[0] >= H and image.shape[1] > W
    # The maps lie right of the 3-D view and inside the image, without overlapping each other.
    boxes = [lay.map_box(p) for p in range(4)]
    assert boxes[0][0] >= W
    assert all(a[2] < b[0] for a, b in itertools.pairwise(boxes))
    assert boxes[-1][2] <= lay.width and boxes[-1][3] <= lay.caption_box_px[1]


def _is_red(rgb: np.ndarray) -> np.ndarray:
    rgb = rgb.astype(int)
    return (rgb[..., 0] > 120) & (rgb[..., 1] < 40) & (rgb[..., 2] < 40)


def _is_reddish(rgb: np.ndarray) -> bool:
    """Red, if on a face turned from the light: not the black background, not the grey floor."""
    r, g, b = (int(v) for v in rgb)
    return r >= 60 and 4 * max(g, b) <= r


def test_three_d_view_shows_the_red_box(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    model, data = scene
    image = renderer.render(data, tactile_frames())
    view = image[:H, :W]
    red = _is_red(view)
    assert red.sum() > 0.01 * W * H
    # The floor is grey, not red: the box does not fill the view.
    assert red.sum() < 0.5 * W * H
    # The box is where the camera puts it: its centre's pixel is red.
    column, row = _pixel_of(VIEW, model, data.body("box").xpos, W, H)
    assert _is_reddish(view[row, column])


def test_lit_texel_is_brighter_than_an_unlit_one(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    image = renderer.render(scene[1], tactile_frames())
    lay = renderer.layout
    lit = pixel(image, lay.cell_centre(INDEX, *LIT))
    patch = pixel(image, lay.cell_centre(INDEX, 6, 2))
    unlit = pixel(image, lay.cell_centre(INDEX, 0, 0))
    assert lit.sum() > patch.sum() > unlit.sum()
    np.testing.assert_array_equal(lit, force_colours(np.array(1.0)).astype(int))
    np.testing.assert_array_equal(unlit, force_colours(np.array(0.0)).astype(int))


INFERNO_ENDS = {0.0: (0, 0, 4), 1.0: (252, 255, 164)}
"""The colour map's ends (black at no force, pale yellow at full scale), written out: a new map shows."""


@pytest.mark.parametrize("fraction", [0.0, 0.25, 0.5, 0.75, 1.0, 1.5])
@pytest.mark.parametrize(
    ("pad", "row", "column"), [(INDEX, 0, 0), (THUMB, ROWS - 1, COLUMNS - 1), (RING, 5, 2)]
)
def test_a_pressed_texel_shows_its_force_s_colour_in_its_cell(
    renderer: SceneRenderer,
    scene: tuple[mujoco.MjModel, mujoco.MjData],
    pad: int,
    row: int,
    column: int,
    fraction: float,
) -> None:
    """The cell is found from the map's box alone (row 0 at the bottom), the colour from matplotlib."""
    forces = np.zeros((ROWS, COLUMNS))
    forces[row, column] = fraction * FULL_SCALE_FORCE_N
    frame = TactileFrame.from_forces(forces)
    frames: list[TactileFrame | None] = [None] * 4
    frames[pad] = frame
    image = renderer.render(scene[1], frames)
    lay = renderer.layout
    x0, _, _, y1 = lay.map_box(pad)
    cell = lay.cell_px

    # 3 px in from the cell's corner: inside a saturation outline (2 px wide) and clear of the
    # barycentre dot that a lone pressed texel carries at its centre (radius 3 px at 15 px cells).
    assert cell == 15

    def fill(r: int, c: int) -> np.ndarray:
        return image[y1 - (r + 1) * cell + 3, x0 + c * cell + 3].astype(int)

    pressed_n = float(frame.forces_n[row, column])
    assert pressed_n == pytest.approx(min(fraction, 1.0) * FULL_SCALE_FORCE_N, rel=0.02, abs=0.02)
    scale = min(pressed_n / FULL_SCALE_FORCE_N, 1.0)
    expected = np.rint(np.asarray(matplotlib.colormaps["inferno"](scale)[:3]) * 255)
    np.testing.assert_allclose(fill(row, column), expected, atol=3)
    end = 0.0 if fraction == 0.0 else (1.0 if fraction >= 1.0 else None)
    if end is not None:
        np.testing.assert_allclose(fill(row, column), INFERNO_ENDS[end], atol=2)
    # The texel beside it, unpressed, shows zero force; the pads without a frame show no data.
    beside = (row, column - 1) if column > 0 else (row, column + 1)
    np.testing.assert_allclose(fill(*beside), INFERNO_ENDS[0.0], atol=2)
    for other in range(4):
        if other != pad:
            np.testing.assert_array_equal(pixel(image, lay.cell_centre(other, row, column)), NO_DATA_COLOUR)


def test_rows_are_drawn_tip_up_and_columns_left_to_right(renderer: SceneRenderer) -> None:
    lay = renderer.layout
    low = lay.cell_centre(INDEX, 0, 0)
    high = lay.cell_centre(INDEX, ROWS - 1, COLUMNS - 1)
    assert high[1] < low[1]  # the tip (last row) is above the proximal row
    assert high[0] > low[0]  # +x (last column) is on the right


def test_saturated_cell_is_outlined(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    image = renderer.render(scene[1], tactile_frames())
    lay = renderer.layout
    x0, y0, _, y1 = lay.cell_box(THUMB, *SATURATED)
    np.testing.assert_array_equal(pixel(image, (x0 + 1, (y0 + y1) // 2)), SATURATION_COLOUR)
    # An unsaturated lit cell carries no outline.
    x0, y0, _, y1 = lay.cell_box(INDEX, *LIT)
    assert not np.array_equal(pixel(image, (x0 + 1, (y0 + y1) // 2)), SATURATION_COLOUR)


def test_barycentre_dot_sits_at_the_contact_point(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    frames = tactile_frames()
    image = renderer.render(scene[1], frames)
    lay = renderer.layout
    for pad in (INDEX, THUMB):
        frame = frames[pad]
        assert frame is not None
        contact = frame.contact()
        assert contact is not None
        np.testing.assert_array_equal(
            pixel(image, lay.pad_point_px(pad, contact.point_pad)), BARYCENTRE_COLOUR
        )
    # A pad without contact has no dot anywhere in its map.
    x0, y0, x1, y1 = lay.map_box(MIDDLE)
    middle = image[y0:y1, x0:x1]
    assert not np.any(np.all(middle == BARYCENTRE_COLOUR, axis=-1))


def test_none_frame_renders_an_empty_no_data_map(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    image = renderer.render(scene[1], tactile_frames())
    lay = renderer.layout
    for row in range(ROWS):
        for column in range(COLUMNS):
            np.testing.assert_array_equal(pixel(image, lay.cell_centre(RING, row, column)), NO_DATA_COLOUR)
    x0, y0, x1, y1 = lay.map_box(RING)
    ring = image[y0:y1, x0:x1]
    for marker in (SATURATION_COLOUR, BARYCENTRE_COLOUR):
        assert not np.any(np.all(ring == marker, axis=-1))


def test_caption_changes_only_the_caption_strip(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    frames = tactile_frames()
    a = renderer.render(scene[1], frames, caption="t = 0.00 s")
    b = renderer.render(scene[1], frames, caption="t = 9.99 s")
    y0 = renderer.layout.caption_box_px[1]
    np.testing.assert_array_equal(a[:y0], b[:y0])
    assert not np.array_equal(a[y0:], b[y0:])


def test_render_leaves_model_and_data_unchanged(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    model, data = scene
    qpos, time, xpos = data.qpos.copy(), data.time, data.xpos.copy()
    shadowsize, offwidth = model.vis.quality.shadowsize, model.vis.global_.offwidth
    renderer.render(data, tactile_frames())
    np.testing.assert_array_equal(data.qpos, qpos)
    np.testing.assert_array_equal(data.xpos, xpos)
    assert data.time == time
    assert model.vis.quality.shadowsize == shadowsize
    assert model.vis.global_.offwidth == offwidth


def test_default_view_follows_the_model(scene: tuple[mujoco.MjModel, mujoco.MjData]) -> None:
    """With no view, MuJoCo's default free camera for the model: the box is at its pixel."""
    model, data = scene
    with SceneRenderer(model, width=W, height=H) as r:
        image = r.render(data, [None] * 4)
    camera = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, camera)
    default = CameraView(
        lookat=tuple(camera.lookat),
        distance_m=camera.distance,
        azimuth_deg=camera.azimuth,
        elevation_deg=camera.elevation,
    )
    column, row = _pixel_of(default, model, data.body("box").xpos, W, H)
    assert _is_reddish(image[row, column])


# -- the hand, where the camera must see it --------------------------------------------------------

HAND_VIEW = CameraView(lookat=(0.0, 0.0, 0.05), distance_m=0.4, azimuth_deg=180.0, elevation_deg=-20.0)
"""Looks at the palm's front from 0.4 m, a little from above: every fingertip and the palm in view."""


def _camera_frame(view: CameraView) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eye [m, world] and the unit forward, up and right axes of a free camera (MuJoCo's convention)."""
    az, el = np.radians(view.azimuth_deg), np.radians(view.elevation_deg)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
    eye = np.asarray(view.lookat) - view.distance_m * forward
    return eye, forward, up, np.cross(forward, up)


def _focal_px(model: mujoco.MjModel, height: int) -> float:
    """Pinhole focal length [px] from the model's vertical field of view."""
    return 0.5 * height / np.tan(np.radians(model.vis.global_.fovy) / 2)


def _pixel_of(
    view: CameraView, model: mujoco.MjModel, p_world: np.ndarray, w: int, h: int
) -> tuple[int, int]:
    """(column, row) of the pixel that a point [m, world] projects into; row 0 is the top."""
    eye, forward, up, right = _camera_frame(view)
    v = np.asarray(p_world) - eye
    f = _focal_px(model, h)
    x = w / 2 + f * (v @ right) / (v @ forward)
    y = h / 2 - f * (v @ up) / (v @ forward)
    column, row = int(np.floor(x)), int(np.floor(y))
    assert 0 <= column < w and 0 <= row < h, f"{p_world} projects outside the view, to ({x:.1f}, {y:.1f})"
    return column, row


def _geom_seen_at(
    view: CameraView, model: mujoco.MjModel, data: mujoco.MjData, pixel: tuple[int, int], w: int, h: int
) -> int:
    """The geom a ray from the eye through the pixel's centre meets first, or -1 for none."""
    eye, forward, up, right = _camera_frame(view)
    f = _focal_px(model, h)
    column, row = pixel
    direction = forward + (column + 0.5 - w / 2) / f * right - (row + 0.5 - h / 2) / f * up
    geom = np.array([-1], dtype=np.int32)
    mujoco.mj_ray(model, data, eye, direction, None, 1, -1, geom)
    return int(geom[0])


def _background(view: CameraView) -> np.ndarray:
    """What the renderer draws where nothing is: the view of an empty model, one colour throughout."""
    empty = mujoco.MjModel.from_xml_string("<mujoco/>")
    data = mujoco.MjData(empty)
    mujoco.mj_forward(empty, data)
    with SceneRenderer(empty, width=W, height=H, view=view) as r:
        pixels = r.render(data, [None] * 4)[:H, :W].reshape(-1, 3)
    assert np.all(pixels == pixels[0])
    return pixels[0]


def test_the_hand_is_drawn_where_the_camera_sees_it_and_nothing_elsewhere() -> None:
    model = mujoco.MjModel.from_xml_string(hand_mjcf())
    data = mujoco.MjData(model)
    background = _background(HAND_VIEW)
    home = HOME_POSE.copy()
    flexed = HOME_POSE.copy()
    flexed[Finger.INDEX.joints.start + 1] = 1.4  # the index knuckle bent: its tip drops towards the palm
    with SceneRenderer(model, width=W, height=H, view=HAND_VIEW) as r:
        seen = {}
        for name, pose in (("home", home), ("flexed", flexed)):
            data.qpos[:] = pose
            mujoco.mj_forward(model, data)
            image = r.render(data, [None] * 4)[:H, :W]
            points = {f"{f.label}_tip": data.site(f"{f.label}_tip").xpos for f in Finger}
            points["palm"] = data.geom("palm_col").xpos
            seen[name] = {k: _pixel_of(HAND_VIEW, model, p, W, H) for k, p in points.items()}
            for what, pixel in seen[name].items():
                assert _geom_seen_at(HAND_VIEW, model, data, pixel, W, H) >= 0, (name, what)
                assert not np.array_equal(image[pixel[1], pixel[0]], background), (name, what)
            if name == "flexed":
                # Where nothing is, the background: the corners, and where the index tip was.
                empty = [(0, 0), (W - 1, 0), (0, H - 1), (W - 1, H - 1), seen["home"]["index_tip"]]
                for pixel in empty:
                    assert _geom_seen_at(HAND_VIEW, model, data, pixel, W, H) == -1, pixel
                    np.testing.assert_array_equal(image[pixel[1], pixel[0]], background)


@pytest.mark.parametrize("n", [0, 3, 5])
def test_frames_must_match_pads(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData], n: int
) -> None:
    with pytest.raises(ConfigError, match="one TactileFrame or None per pad"):
        renderer.render(scene[1], [None] * n)


def test_frames_must_be_tactile_frames(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    with pytest.raises(ConfigError, match="'middle'"):
        renderer.render(scene[1], [None, np.zeros((ROWS, COLUMNS)), None, None])  # type: ignore[list-item]


@pytest.mark.parametrize(
    ("width", "height"),
    [(641, 480), (640, 481), (10, 480), (640, 0), (320.0, 240), (True, 240)],
)
def test_size_out_of_range_is_rejected(
    scene: tuple[mujoco.MjModel, mujoco.MjData], width: object, height: object
) -> None:
    with pytest.raises(ConfigError, match=r"offwidth|offheight"):
        SceneRenderer(scene[0], width=width, height=height)  # type: ignore[arg-type]


@pytest.mark.parametrize("names", [(), ("index", "index"), ("index", ""), "index"])
def test_bad_pad_names_are_rejected(scene: tuple[mujoco.MjModel, mujoco.MjData], names: object) -> None:
    with pytest.raises(ConfigError, match="pad_names"):
        SceneRenderer(scene[0], width=W, height=H, pad_names=names)  # type: ignore[arg-type]


def test_fewer_pads_give_a_narrower_panel(scene: tuple[mujoco.MjModel, mujoco.MjData]) -> None:
    with SceneRenderer(scene[0], width=W, height=H, pad_names=("thumb",)) as r:
        image = r.render(scene[1], [TactileFrame.zeros()])
    assert image.shape[1] < CompositeLayout.for_view(W, H, 4).width
    assert image.shape[1] % MACRO_BLOCK_PX == 0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"distance_m": 0.0},
        {"distance_m": float("nan")},
        {"elevation_deg": 95.0},
        {"azimuth_deg": float("inf")},
        {"lookat": (0.0, 0.0)},
    ],
)
def test_bad_camera_view_is_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        CameraView(**kwargs)  # type: ignore[arg-type]


def test_render_after_close_is_rejected(scene: tuple[mujoco.MjModel, mujoco.MjData]) -> None:
    r = SceneRenderer(scene[0], width=W, height=H, view=VIEW)
    r.close()
    r.close()
    with pytest.raises(ConfigError, match="after close"):
        r.render(scene[1], [None] * 4)


def test_layout_is_valid_for_small_and_large_views() -> None:
    for w, h in [(64, 64), (320, 240), (640, 480), (1920, 1080)]:
        lay = CompositeLayout.for_view(w, h, 4)
        assert lay.width % MACRO_BLOCK_PX == 0 and lay.height % MACRO_BLOCK_PX == 0
        assert lay.height >= h + (lay.caption_box_px[3] - lay.caption_box_px[1])
        _, _, x1, y1 = lay.map_box(3)
        assert x1 <= lay.width and y1 <= lay.caption_box_px[1]
        assert lay.colourbar_box_px[3] <= lay.legend_y_px <= lay.caption_box_px[1]


def test_video_round_trip(
    tmp_path: Path, renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    """Frames come back in order, at their size, close to what went in.

    Frame k lights texel row k of the index pad, so frames differ where the
    decoder could mix them up.
    """
    model, data = scene
    path = tmp_path / "clip.mp4"
    sent = []
    with VideoWriter(path, fps=30.0) as video:
        for row in range(ROWS):
            mujoco.mj_step(model, data)
            forces = np.zeros((ROWS, COLUMNS))
            forces[row, :] = 1.0
            frames = [TactileFrame.from_forces(forces), None, None, None]
            sent.append(renderer.render(data, frames, caption=f"frame {row}"))
            video.append(sent[-1])
        assert video.n_frames == ROWS
    n_counted, duration_s = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n_counted == ROWS
    assert duration_s == pytest.approx(ROWS / 30.0, abs=0.05)
    decoded = decode_mp4(path)
    assert decoded.size == ROWS * sent[0].size
    decoded = decoded.reshape(ROWS, *sent[0].shape).astype(int)
    for k in range(ROWS):
        errors = [np.abs(decoded[k] - image.astype(int)).mean() for image in sent]
        # H.264 is lossy, but each decoded frame is nearest the one sent in its place.
        assert errors[k] < 6.0
        assert int(np.argmin(errors)) == k


def decode_mp4(path: Path) -> np.ndarray:
    """All frames of an MP4 as flat RGB bytes.

    ffmpeg is run directly: imageio's FFMPEG reader leaves its pipes open once
    ffmpeg has exited, which the test suite reports as a ResourceWarning.
    """
    result = subprocess.run(
        [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-v",
            "error",
            "-i",
            str(path),
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-",
        ],
        capture_output=True,
        check=True,
    )
    return np.frombuffer(result.stdout, dtype=np.uint8)


def test_video_rejects_bad_frames(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "bad.mp4") as video:
        with pytest.raises(ConfigError, match="uint8"):
            video.append(np.zeros((32, 32, 3), dtype=np.float32))
        with pytest.raises(ConfigError, match="multiples of 16"):
            video.append(np.zeros((30, 32, 3), dtype=np.uint8))
        video.append(np.zeros((32, 32, 3), dtype=np.uint8))
        with pytest.raises(ConfigError, match="first frame's shape"):
            video.append(np.zeros((32, 48, 3), dtype=np.uint8))
        assert video.n_frames == 1
    with pytest.raises(ConfigError, match="after close"):
        video.append(np.zeros((32, 32, 3), dtype=np.uint8))


@pytest.mark.parametrize("name", ["missing-dir/clip.mp4", "clip.avi", ""])
def test_video_rejects_bad_paths(tmp_path: Path, name: str) -> None:
    path = tmp_path / name if name else ""
    with pytest.raises(ConfigError, match=r"path|directory"):
        VideoWriter(path)


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan")])
def test_video_rejects_bad_fps(tmp_path: Path, fps: float) -> None:
    with pytest.raises(ConfigError, match="fps"):
        VideoWriter(tmp_path / "clip.mp4", fps=fps)


def test_force_label_follows_the_summed_force(
    renderer: SceneRenderer, scene: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    lay = renderer.layout
    x0, y0, x1, _ = lay.map_box(INDEX)
    label = (slice(lay.force_y_px, y0), slice(x0, x1))
    light = np.full((ROWS, COLUMNS), 0.01)
    a = renderer.render(scene[1], [TactileFrame.from_forces(light), None, None, None])
    b = renderer.render(scene[1], [TactileFrame.from_forces(2 * light), None, None, None])
    assert not np.array_equal(a[label], b[label])
    # The pad name above it is static.
    name = (slice(lay.name_y_px, lay.force_y_px), slice(x0, x1))
    np.testing.assert_array_equal(a[name], b[name])
    assert a[name].astype(int).var() > 0
