"""Renderer, bodies, scene and sensor defects of the simulator: known answers and the truth's
visibility rule checked against the rendered buffers."""

import numpy as np
import pytest

from gaitlab.calibration import CameraCalibration, Intrinsics, camera_mount, default_rig
from gaitlab.errors import InputError
from gaitlab.simulate.body import (
    BODY_PARTS,
    BodyShape,
    Capsules,
    body_capsules,
    draw_appearance,
    keypoint_thickness_m,
)
from gaitlab.simulate.render import CameraRenderer, _capsule_hits, keypoint_visibility
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.scene import (
    BODY_LABEL_BASE,
    FLOOR_LABEL,
    WALKER_LABEL,
    WALL_LABEL,
    WalkerFrame,
    draw_scene,
)
from gaitlab.simulate.sensor import DepthSensorModel, color_image, depth_image
from gaitlab.simulate.session import CAMERA_KEYPOINTS, plan_session, render_frame
from gaitlab.skeleton import CAMERAS, KEYPOINT_INDEX, KEYPOINTS

K = Intrinsics(width=160, height=120, fx=130.0, fy=130.0, cx=79.5, cy=59.5)


def _capsule_sdf(p, a, b, r):
    ab = b - a
    h = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-12), 0, 1)
    return np.linalg.norm(p - a - h[:, None] * ab, axis=1) - r


def _sphere_trace(dirs, a, b, r, t_max=5.0):
    """Independent reference: march along each ray by the capsule's signed distance."""
    t = np.zeros(len(dirs))
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    s = np.zeros(len(dirs))
    for _ in range(400):
        d = _capsule_sdf(unit * s[:, None], a, b, r)
        s += np.maximum(d, 0)
    hit = _capsule_sdf(unit * s[:, None], a, b, r) < 1e-6
    t[:] = np.inf
    t[hit] = (unit[hit] * s[hit, None])[:, 2]  # depth = z of the hit
    return t


@pytest.mark.parametrize(
    "a, b, r",
    [
        ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), 0.2),  # a sphere
        ((-0.3, 0.05, 0.9), (0.25, -0.1, 1.3), 0.08),  # oblique capsule
        ((0.05, -0.2, 0.6), (0.0, 0.3, 0.65), 0.05),  # across the view
        ((0.0, 0.0, 0.8), (0.0, 0.02, 1.6), 0.1),  # nearly along the optical axis
    ],
)
def test_capsule_depth_matches_sphere_tracing(a, b, r):
    a, b = np.array(a), np.array(b)
    x = ((np.arange(K.width) - K.cx) / K.fx).astype(np.float32)
    y = ((np.arange(K.height) - K.cy) / K.fy).astype(np.float32)
    dd = (x[None] ** 2 + y[:, None] ** 2 + 1).astype(np.float32)
    got = _capsule_hits(x, y, dd, a, b, r)
    rng = np.random.default_rng(0)
    hits = np.argwhere(np.isfinite(got))
    pick = hits[rng.integers(0, len(hits), 200)]
    rows = np.r_[rng.integers(0, K.height, 200), pick[:, 0]]
    cols = np.r_[rng.integers(0, K.width, 200), pick[:, 1]]
    dirs = np.stack([x[cols], y[rows], np.ones(400)], axis=1).astype(np.float64)
    want = _sphere_trace(dirs, a, b, r)
    g = got[rows, cols]
    both = np.isfinite(want) & np.isfinite(g)
    # Silhouettes agree except on rays grazing the surface (tracing needs many steps there).
    assert (np.isfinite(want) == np.isfinite(g)).mean() > 0.99
    assert both.sum() > 20
    np.testing.assert_allclose(g[both], want[both], atol=2e-4)


def _plain_scene(seed=0):
    handles = WalkerFrame(handle_left_m=(-0.2, 0.22, 0.95), handle_right_m=(-0.2, -0.22, 0.95))
    return draw_scene(np.random.default_rng(seed), path="straight", turn_radius_m=3.0,
                      walker=handles)


def _ball(centre, radius, part="head"):
    c = np.asarray(centre, dtype=float)[None]
    return Capsules(
        a_m=c, b_m=c + np.array([[0, 0, 1e-5]]), radius_m=np.array([radius]),
        label=np.array([BODY_PARTS.index(part)]), albedo=np.array([[0.8, 0.2, 0.2]]),
        stripe_m=np.zeros(1), contrast=np.zeros(1),
    )


def test_sphere_in_front_of_camera_known_depth_and_silhouette():
    k = Intrinsics(width=320, height=240, fx=260.0, fy=260.0, cx=159.5, cy=119.5)
    cam = CameraCalibration(name="posture_camera", intrinsics=k,
                            walker_from_camera=camera_mount(x_m=0, y_m=0, z_m=1.2, pitch_deg=0))
    renderer = CameraRenderer(cam, _plain_scene())
    ball = _ball((-0.8, 0.0, 1.2), 0.1)  # 0.8 m straight ahead of the camera
    buf = renderer.render(ball)
    assert buf.depth_m[120, 160] == pytest.approx(0.7, abs=1e-4)
    body = buf.label >= BODY_LABEL_BASE
    expected_px = np.pi * (k.fx * 0.1 / np.sqrt(0.8**2 - 0.1**2)) ** 2
    assert body.sum() == pytest.approx(expected_px, rel=0.03)
    assert (buf.label[body] == BODY_LABEL_BASE + BODY_PARTS.index("head")).all()
    assert buf.color is not None and buf.color[120, 160, 0] > buf.color[120, 160, 1]


def test_floor_and_walls_are_where_the_geometry_says():
    rig = default_rig()
    scene = _plain_scene()
    r = CameraRenderer(rig.gait, scene, width=160, height=120)
    buf = r.render(_ball((5.0, 0, 5.0), 0.01))  # nothing of the body in view
    k = r.intrinsics
    floor = np.argwhere(buf.label == FLOOR_LABEL)
    assert len(floor) > 1000
    vv, uu = floor[:, 0], floor[:, 1]
    pts = k.backproject(np.stack([uu, vv], axis=1).astype(float), buf.depth_m[vv, uu])
    walker = rig.gait.to_walker(pts)
    np.testing.assert_allclose(walker[:, 2], 0.0, atol=1e-4)  # on the floor plane
    wall = np.argwhere(buf.label == WALL_LABEL)
    if len(wall):
        pts = k.backproject(wall[:, ::-1].astype(float), buf.depth_m[wall[:, 0], wall[:, 1]])
        y = np.abs(rig.gait.to_walker(pts)[:, 1])
        assert np.all(np.isclose(y, scene.wall_left_m, atol=2e-3)
                      | np.isclose(y, scene.wall_right_m, atol=2e-3))
    assert (buf.label == WALKER_LABEL).any(), "the walker's frame parts are in the gait view"


@pytest.mark.parametrize("path", ["left", "right"])
def test_cornering_walls_are_concentric_with_the_turn(path):
    rig = default_rig()
    handles = WalkerFrame(handle_left_m=(-0.2, 0.22, 0.95), handle_right_m=(-0.2, -0.22, 0.95))
    scene = draw_scene(np.random.default_rng(4), path=path, turn_radius_m=2.5, walker=handles)
    r = CameraRenderer(rig.posture, scene, width=160, height=120)
    buf = r.render(_ball((5.0, 0, 5.0), 0.01))
    wall = np.argwhere(buf.label == WALL_LABEL)
    assert len(wall) > 50
    pts = r.intrinsics.backproject(wall[:, ::-1].astype(float),
                                   buf.depth_m[wall[:, 0], wall[:, 1]])
    w = rig.posture.to_walker(pts)
    centre_y = 2.5 if path == "left" else -2.5
    rho = np.hypot(w[:, 0], w[:, 1] - centre_y)
    inner = 2.5 - (scene.wall_left_m if path == "left" else scene.wall_right_m)
    outer = 2.5 + (scene.wall_right_m if path == "left" else scene.wall_left_m)
    assert np.all(np.isclose(rho, inner, atol=3e-3) | np.isclose(rho, outer, atol=3e-3))


def test_every_keypoint_lies_inside_the_body():
    scenario = Scenario(duration_s=2.0, seed=3, height_m=1.9, body_width=0.8)
    plan, _ = plan_session(scenario, render_size=(160, 120))
    for kp in plan.keypoints_walker_m["posture_camera"][::10]:
        caps = body_capsules(kp, plan.shape, plan.appearance)
        thick = keypoint_thickness_m(kp, caps)
        assert np.isfinite(thick).all()
        assert np.all((thick > 0.03) & (thick < 0.3))


def _reach(height_m: float) -> tuple[float, float]:
    from gaitlab.simulate.anthropometry import Anthropometry
    from gaitlab.simulate.rig import walker_distance_range_m

    body = Anthropometry.from_scenario(Scenario(height_m=height_m, walker_distance_m=None))
    return walker_distance_range_m(height_m=body.height_m, shoulder_height_m=body.shoulder_height_m,
                                   trunk_m=body.trunk_m, arm_m=body.arm_m)


@pytest.mark.parametrize(
    "height_m, end, seed",
    # The shortest and tallest subjects at both ends of the distances where the hands reach the
    # handles, on the nominal rig.
    [(1.45, 0, 1), (1.45, 1, 2), (1.72, 0, 3), (2.0, 0, 4), (2.0, 1, 5)],
)
def test_visible_keypoints_land_on_the_body_in_one_camera_only(height_m, end, seed):
    own_camera_only = True
    distance_m = round(_reach(height_m)[end], 3)
    scenario = Scenario(duration_s=1.5, seed=seed, height_m=height_m,
                        walker_distance_m=distance_m, rig_variation=0.0)
    plan, _ = plan_session(scenario, render_size=(320, 240))
    renderers = {cam: CameraRenderer(plan.rig.camera(cam), plan.scene) for cam in CAMERAS}
    seen = np.zeros(len(KEYPOINTS), dtype=int)
    for i in range(0, plan.timing.n_frames, 9):
        visible_in = np.zeros(len(KEYPOINTS), dtype=int)
        for cam in CAMERAS:
            kp = plan.keypoints_walker_m[cam][i]
            caps = body_capsules(kp, plan.shape, plan.appearance)
            buf = renderers[cam].render(caps, color=False)
            uv, vis = keypoint_visibility(kp, caps, buf, renderers[cam])
            kp_cam = plan.rig.camera(cam).from_walker(kp)
            thick = keypoint_thickness_m(kp_cam, caps.transformed(
                plan.rig.camera(cam).camera_from_walker))
            for j in np.flatnonzero(vis):
                iu, iv = (int(np.floor(c + 0.5)) for c in uv[j])
                assert buf.label[iv, iu] >= BODY_LABEL_BASE, (cam, KEYPOINTS[j])
                assert abs(buf.depth_m[iv, iu] - kp_cam[j, 2]) <= thick[j]
                if own_camera_only:  # the heels (no pose keypoint) are the gait camera's too
                    heels = ("l_heel", "r_heel") if cam == "gait_camera" else ()
                    assert KEYPOINTS[j] in CAMERA_KEYPOINTS[cam] + heels, (cam, KEYPOINTS[j])
            visible_in += vis
        assert visible_in.max() <= 1
        seen += visible_in
    # Each camera sees several of its own keypoints.
    for cam in CAMERAS:
        own = [KEYPOINT_INDEX[n] for n in CAMERA_KEYPOINTS[cam]]
        assert (seen[own] > 0).sum() >= 3, (cam, seen)
    # The hands rest on the handles, inside the posture camera's image.
    k = plan.rig.posture.intrinsics
    for name in ("l_wrist", "r_wrist"):
        wrist = plan.keypoints_walker_m["posture_camera"][:, KEYPOINT_INDEX[name]]
        u, v = plan.rig.posture.project_walker(wrist).T
        assert np.all((u > 0) & (u < k.width) & (v > 0) & (v < k.height)), name


def test_a_keypoint_hidden_behind_a_solid_is_not_visible():
    plan, _ = plan_session(Scenario(duration_s=1.0, seed=5), render_size=(320, 240))
    cam = plan.rig.gait
    renderer = CameraRenderer(cam, plan.scene)
    kp = plan.keypoints_walker_m["gait_camera"][0]
    caps = body_capsules(kp, plan.shape, plan.appearance)
    _, vis = keypoint_visibility(kp, caps, renderer.render(caps, color=False), renderer)
    j = next(j for j in np.flatnonzero(vis) if KEYPOINTS[j].endswith("knee"))
    # A ball on the line of sight, 25 cm in front of the knee (more than the thigh is thick).
    centre = cam.to_walker(cam.from_walker(kp[j]) * (1 - 0.25 / np.linalg.norm(
        cam.from_walker(kp[j]))))
    hidden = Capsules.concatenate([caps, _ball(centre, 0.03, part="hand")])
    _, vis2 = keypoint_visibility(kp, hidden, renderer.render(hidden, color=False), renderer)
    assert not vis2[j]
    assert vis2.sum() == vis.sum() - 1


def test_depth_quantisation_grows_with_the_square_of_distance():
    model = DepthSensorModel(disparity_noise_px=0.0, edge_dropout=0.0, patches_per_frame=0,
                             dead_pixel_rate=0.0, shadows=False, border_px=(0, 0, 0, 0),
                             min_range_m=0.3)
    fx = 519.429
    steps = {}
    for z0 in (1.0, 3.0):
        ramp = np.linspace(z0 - 0.05, z0 + 0.05, 640 * 4, dtype=np.float32).reshape(4, 640)
        mm = depth_image(ramp, fx_px=fx, rng=np.random.default_rng(0), model=model)
        levels = np.unique(mm)
        steps[z0] = np.median(np.diff(levels))
        # Exact inverse-disparity levels.
        assert np.abs(mm.astype(float) / 1000 - ramp).max() <= steps[z0] / 1000
    fb = fx * model.baseline_m
    assert steps[3.0] / steps[1.0] == pytest.approx(9.0, rel=0.25)  # ∝ z²
    assert steps[3.0] == pytest.approx(1000 * 9.0 * model.subpixel / fb, rel=0.2)


def test_depth_range_limits_shadows_and_holes():
    model = DepthSensorModel(patches_per_frame=0, dead_pixel_rate=0.0, border_px=(0, 0, 0, 0))
    z = np.full((120, 160), 2.5, dtype=np.float32)
    z[40:80, 60:100] = 0.8  # a box in front of a wall
    z[:, :5] = 0.25  # too near
    z[:, -5:] = 12.0  # too far
    z[0, 80] = np.inf  # nothing there
    mm = depth_image(z, fx_px=130.0, rng=np.random.default_rng(1), model=model)
    assert mm.dtype == np.uint16
    assert (mm[:, :5] == 0).all() and (mm[:, -5:] == 0).all() and mm[0, 80] == 0
    # Projector shadow: left of the box, as wide as the disparity difference (in px).
    fb = 130.0 * model.baseline_m
    width = fb / 0.8 - fb / 2.5
    row = mm[60, 5:60]
    dark = np.flatnonzero(row[::-1] == 0)
    run = next((k for k in range(len(dark)) if dark[k] != k), len(dark))
    assert run == pytest.approx(width, abs=2)
    # Elsewhere most pixels are valid and right to within the quantisation.
    inside = mm[45:75, 65:95]
    assert (inside > 0).mean() > 0.9
    assert np.abs(inside[inside > 0].astype(int) - 800).max() < 10
    wall = np.full((240, 320), 2.0, dtype=np.float32)
    holes = depth_image(wall, fx_px=260.0, rng=np.random.default_rng(2),
                        model=DepthSensorModel(patches_per_frame=4, border_px=(0, 0, 0, 0)))
    assert 0.002 < (holes == 0).mean() < 0.2


def test_sensor_output_depends_only_on_its_generator():
    z = np.random.default_rng(2).uniform(0.5, 4, (60, 80)).astype(np.float32)
    a = depth_image(z, fx_px=65.0, rng=np.random.default_rng(7))
    b = depth_image(z, fx_px=65.0, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    rad = np.random.default_rng(3).uniform(0, 1, (60, 80, 3)).astype(np.float32)
    c1 = color_image(rad, rng=np.random.default_rng(8))
    c2 = color_image(rad, rng=np.random.default_rng(8))
    np.testing.assert_array_equal(c1, c2)
    assert c1.dtype == np.uint8 and c1.shape == (60, 80, 3)
    assert 1.0 < np.std(c1.astype(float) - np.clip(rad * 255, 0, 255)) < 12


def test_appearance_and_shape_vary_with_the_seed_and_width():
    looks = {draw_appearance(np.random.default_rng(s)).shirt_rgb for s in range(8)}
    assert len(looks) > 4
    thin, wide = BodyShape.typical(width_scale=0.8), BodyShape.typical(width_scale=1.3)
    assert wide.torso_width_m > thin.torso_width_m * 1.5
    with pytest.raises(InputError, match="limb_radius_m"):
        BodyShape(limb_radius_m={}, head_radius_m=0.1, torso_width_m=0.3, torso_depth_m=0.2,
                  pelvis_width_m=0.3)


def test_full_resolution_frame_is_rendered_and_deterministic():
    plan, _ = plan_session(Scenario(duration_s=1.0, seed=11))
    a = render_frame(plan, 3)
    b = render_frame(plan, 3)
    for cam in CAMERAS:
        assert a.color[cam].shape == (480, 640, 3) and a.depth[cam].shape == (480, 640)
        np.testing.assert_array_equal(a.color[cam], b.color[cam])
        np.testing.assert_array_equal(a.depth[cam], b.depth[cam])
        assert (a.depth[cam] > 0).mean() > 0.4
    assert a.visible["posture_camera"].sum() >= 5
    assert a.visible["gait_camera"].sum() >= 3
    with pytest.raises(InputError, match="frame index"):
        render_frame(plan, plan.timing.n_frames)


def test_registration_borders_and_surfaces_that_return_nothing():
    wall = np.full((480, 640), 1.5, dtype=np.float32)
    model = DepthSensorModel(patches_per_frame=0, dead_pixel_rate=0.0, edge_dropout=0.0,
                             border_px=(20, 55, 16, 30))
    p = np.zeros_like(wall)
    p[200:280, 300:400] = 1.0  # a surface that returns no pattern at all
    p[300:380, 300:400] = 0.5
    mm = depth_image(wall, fx_px=519.4, rng=np.random.default_rng(3), model=model, dropout_p=p)
    zero = mm == 0
    assert zero[:, :20].all() and zero[:, -55:].all() and zero[:16].all() and zero[-30:].all()
    assert not zero[16:-30, 20:-55][:150].any()  # nothing lost above the dark patches
    assert zero[200:280, 300:400].all()
    assert 0.2 < zero[300:380, 300:400].mean() < 0.8
    near = depth_image(np.full((48, 64), 0.5, dtype=np.float32), fx_px=52.0,
                       rng=np.random.default_rng(4), model=model)
    assert (near == 0).all()  # nearer than the Astra's 0.6 m
