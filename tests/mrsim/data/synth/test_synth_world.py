"""The synthetic hall: floor plan, faces, textures, and the rasteriser's exact geometry."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.data.synth import layout
from mrsim.data.synth.render import Renderer
from mrsim.data.synth.world import WORLD_SEED, FaceSet, World, build_faces, build_world
from mrsim.data.types import PinholeCamera

CAMERA = PinholeCamera(752, 480, 458.654, 457.296, 367.215, 248.375, distortion=(0, 0, 0, 0))


@pytest.fixture(scope="module")
def boxes():
    return layout.hall_layout(WORLD_SEED)


@pytest.fixture(scope="module")
def world():
    return build_world(WORLD_SEED)


# -- floor plan ----------------------------------------------------------------------------


def test_hall_holds_dozens_of_machines_pillars_and_shelves(boxes):
    kinds = [b.kind for b in boxes]
    assert kinds.count("machine") + kinds.count("cabinet") >= 36
    assert kinds.count("pillar") >= 2 and kinds.count("shelf") >= 6
    assert kinds.count("platform") == 1
    size = np.subtract(layout.HALL_MAX_XYZ, layout.HALL_MIN_XYZ)
    np.testing.assert_allclose(size, (25.0, 20.0, 8.0))


def test_boxes_stay_inside_the_hall_and_out_of_the_corridors(boxes):
    lo_h, hi_h = np.array(layout.HALL_MIN_XYZ), np.array(layout.HALL_MAX_XYZ)
    for b in boxes:
        assert np.all(np.array(b.min_xyz) >= lo_h - 1e-9) and np.all(
            np.array(b.max_xyz) <= hi_h + 1e-9
        )
        assert np.all(np.array(b.size_xyz) > 0)
        if b.kind == "platform":  # the take-off table stands in the take-off corridor
            continue
        margin_m = {"pillar": 0.2, "shelf": 0.3}.get(b.kind, 0.4)
        for c in layout.CORRIDORS:
            gap = layout.rect_segment_distance(b.min_xyz[:2], b.max_xyz[:2], c.a_xy, c.b_xy)
            assert gap >= c.radius_m + margin_m - 1e-9, (b, c)


def test_standing_boxes_do_not_overlap(boxes):
    on_floor = [b for b in boxes if b.min_xyz[2] <= layout.FLOOR_Z + 1e-9]
    for i, a in enumerate(on_floor):
        for b in on_floor[i + 1 :]:
            overlap = all(
                a.min_xyz[k] < b.max_xyz[k] and b.min_xyz[k] < a.max_xyz[k] for k in (0, 1)
            )
            assert not overlap, (a, b)


def test_layout_is_deterministic_and_seeded(boxes):
    fresh = layout.hall_layout.__wrapped__  # bypass the per-process memo
    assert fresh(WORLD_SEED) == boxes
    assert fresh(WORLD_SEED + 1) != boxes


def test_clearance_is_signed_distance_to_boxes_and_walls():
    box = layout.Box("machine", (0.0, 0.0, -1.6), (1.0, 1.0, 0.0))
    pts = np.array([[2.0, 0.5, 0.0], [0.5, 0.5, -1.0], [0.5, 0.5, 6.3]])
    d = layout.box_clearance_m(pts, (box,))
    np.testing.assert_allclose(d, [1.0, -0.5, 0.1], atol=1e-9)


def test_the_real_machine_hall_flights_stay_in_free_space(shared_data, boxes):
    from mrsim.data.tum import read_tum

    for name in ("MH_01_easy", "MH_02_easy", "MH_03_medium", "MH_04_difficult", "MH_05_difficult"):
        gt = read_tum(shared_data / "euroc_gt" / f"{name}.txt")
        clearance = layout.box_clearance_m(gt.positions_xyz[::4], boxes)
        assert clearance.min() > 0.1, f"{name} comes within {clearance.min():.2f} m of a box"


# -- faces and textures --------------------------------------------------------------------


def test_faces_are_rectangles_with_outward_unit_normals(boxes):
    faces = build_faces(boxes)
    assert len(faces) > 300
    u, v, n = faces.u_xyz, faces.v_xyz, faces.normal_xyz
    np.testing.assert_allclose(np.sum(u * v, axis=1), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    # u right and v down seen from the front: u x v points into the face (against the normal)
    np.testing.assert_allclose(
        np.cross(u, v) / np.linalg.norm(np.cross(u, v), axis=1)[:, None], -n, atol=1e-9
    )
    centre = faces.origin_xyz + 0.5 * (u + v)
    inside_hall = np.all(
        (centre >= np.array(layout.HALL_MIN_XYZ) - 1e-9)
        & (centre <= np.array(layout.HALL_MAX_XYZ) + 1e-9),
        axis=1,
    )
    assert inside_hall.all()


def test_every_surface_has_its_own_texture(world):
    import cv2

    thumbs = []
    for pyr in world.mips:
        t = pyr[0].astype(np.float64)
        assert t.std() > 15, "a texture without contrast"
        thumbs.append(t)

    small = np.array(
        [cv2.resize(t, (12, 12), interpolation=cv2.INTER_AREA).ravel() for t in thumbs]
    )
    small = (small - small.mean(1, keepdims=True)) / small.std(1, keepdims=True)
    corr = small @ small.T / small.shape[1]
    np.fill_diagonal(corr, 0.0)
    assert corr.max() < 0.95
    digests = {hash(pyr[0].tobytes()) for pyr in world.mips}
    assert len(digests) == len(world.mips)


def test_world_memory_is_modest(world):
    assert world.texture_bytes < 64 * 1024 * 1024


# -- the rasteriser on analytic scenes -----------------------------------------------------


def _single_face_world(texture: np.ndarray, origin, u, v, normal) -> World:
    faces = FaceSet(
        ("wall",),
        np.array([origin], float),
        np.array([u], float),
        np.array([v], float),
        np.array([normal], float),
    )
    return World(0, (), faces, [texture])


def _look_along_z(C=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = C
    return T


def test_depth_of_a_fronto_parallel_wall_is_exact():
    tex = np.full((200, 200), 128, np.uint8)
    w = _single_face_world(tex, (-10, -10, 5.0), (20, 0, 0), (0, 20, 0), (0, 0, -1))
    image, inv_depth = Renderer(w, CAMERA).render(_look_along_z())
    assert (image == 128).all()
    np.testing.assert_allclose(1.0 / inv_depth, 5.0, rtol=1e-5)


def test_depth_of_a_slanted_plane_matches_ray_casting():
    rng = np.random.default_rng(1)
    tex = rng.integers(0, 255, (300, 300), dtype=np.uint8)
    n = np.array([0.3, -0.2, -1.0])
    n /= np.linalg.norm(n)
    u = np.cross(n, [0, 1, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    centre = np.array([0.2, -0.1, 6.0])
    w = _single_face_world(tex, centre - 15 * u - 15 * v, 30 * u, 30 * v, n)
    _, inv_depth = Renderer(w, CAMERA).render(_look_along_z())
    ys, xs = np.mgrid[0:480:37, 0:752:41]
    rays = np.stack(
        [(xs - CAMERA.cu) / CAMERA.fu, (ys - CAMERA.cv) / CAMERA.fv, np.ones_like(xs, float)], -1
    )
    z_true = (n @ centre) / (rays @ n)
    np.testing.assert_allclose(1.0 / inv_depth[ys, xs], z_true, rtol=2e-5)


@pytest.mark.parametrize("distance_m", [2.0, 9.0, 30.0])  # texture levels 0, 1..2 and coarse
def test_texels_land_where_the_camera_model_projects_them(distance_m):
    tex = np.zeros((400, 400), np.uint8)
    tex[180:220, 180:220] = 255  # a bright square around the face centre
    C = np.array([0.0123, -0.0371, 0.0])  # puts the centre at a fractional pixel
    w = _single_face_world(tex, (-2, -2, distance_m), (4, 0, 0), (0, 4, 0), (0, 0, -1))
    image, _ = Renderer(w, CAMERA).render(_look_along_z(C))
    img = image.astype(np.float64)
    ys, xs = np.mgrid[0:480, 0:752]
    centroid = np.array([(img * xs).sum(), (img * ys).sum()]) / img.sum()
    expected = CAMERA.K @ (np.array([0, 0, distance_m]) - C)
    np.testing.assert_allclose(centroid, expected[:2] / expected[2], atol=0.05)


def test_nearer_faces_hide_farther_ones_and_back_faces_are_culled():
    near = np.full((50, 50), 200, np.uint8)
    far = np.full((50, 50), 50, np.uint8)
    faces = FaceSet(
        ("wall", "wall", "wall"),
        np.array([[-1, -1, 3.0], [-10, -10, 8.0], [-10, -10, 2.0]]),
        np.array([[2, 0, 0], [20, 0, 0], [20, 0, 0]], float),
        np.array([[0, 2, 0], [0, 20, 0], [0, 20, 0]], float),
        np.array([[0, 0, -1], [0, 0, -1], [0, 0, 1]], float),  # the third faces away
    )
    w = World(0, (), faces, [near, far, far])
    image, inv_depth = Renderer(w, CAMERA).render(_look_along_z())
    assert image[240, 367] == 200 and image[10, 10] == 50
    assert abs(1 / inv_depth[240, 367] - 3.0) < 1e-4 and abs(1 / inv_depth[10, 10] - 8.0) < 1e-3


def test_a_face_crossing_the_near_plane_is_clipped_not_dropped():
    tex = np.full((100, 100), 90, np.uint8)
    # the floor under the camera, from 1 m behind to 10 m ahead, 0.5 m below (y down)
    w = _single_face_world(tex, (-5, 0.5, -1.0), (10, 0, 0), (0, 0, 11), (0, -1, 0))
    image, inv_depth = Renderer(w, CAMERA).render(_look_along_z())
    assert (image[-1] == 90).all() and (image[0] == 0).all() and (inv_depth[0] == 0).all()
    ray_y = (479 - CAMERA.cv) / CAMERA.fv
    np.testing.assert_allclose(1.0 / inv_depth[-1], 0.5 / ray_y, rtol=1e-5)


def test_the_hall_renders_fully_covered_and_deterministic(world):
    T = np.eye(4)
    T[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # camera z along world +x
    T[:3, 3] = (4.6, 1.0, 0.5)
    r = Renderer(world, CAMERA)
    a, inv_a = r.render(T)
    b, inv_b = r.render(T)
    assert np.array_equal(a, b) and np.array_equal(inv_a, inv_b)
    assert (inv_a > 0).all(), "a closed hall leaves no pixel empty"
    assert a.std() > 20


def test_face_ids_name_the_face_that_shows_at_each_sample():
    near = np.full((50, 50), 200, np.uint8)
    far = np.full((50, 50), 50, np.uint8)
    faces = FaceSet(
        ("wall", "wall"),
        np.array([[-1, -1, 3.0], [-10, -10, 8.0]]),
        np.array([[2, 0, 0], [20, 0, 0]], float),
        np.array([[0, 2, 0], [0, 20, 0]], float),
        np.array([[0, 0, -1], [0, 0, -1]], float),
    )
    w = World(0, (), faces, [near, far])
    u = np.array([367, 10, 700, 367])
    v = np.array([240, 10, 470, 250])
    image, inv_depth, ids = Renderer(w, CAMERA).render(_look_along_z(), face_ids=(u, v))
    assert ids.tolist() == [0, 1, 1, 0] and ids.dtype == np.int32
    plain, plain_depth = Renderer(w, CAMERA).render(_look_along_z())
    assert np.array_equal(plain, image) and np.array_equal(plain_depth, inv_depth)


def test_face_ids_in_the_hall_agree_with_the_depth_buffer(world):
    """At every sample the named face's plane gives the drawn inverse depth (-1 where
    nothing was drawn), seen from inside the hall in several directions."""
    r = Renderer(world, CAMERA)
    v, u = (a.ravel() for a in np.mgrid[2:480:9, 3:752:11])
    for yaw in (0.0, 1.3, 2.9):
        c, s = np.cos(yaw), np.sin(yaw)
        T = np.eye(4)
        T[:3, :3] = np.array([[s, 0, c], [-c, 0, s], [0, -1, 0]])  # z forward, horizontal
        T[:3, 3] = (4.6, 1.0, 0.5)
        _, inv_depth, ids = r.render(T, face_ids=(u, v))
        iz = inv_depth[v, u].astype(np.float64)
        assert ((ids >= 0) == (iz > 0)).all() and (ids >= 0).mean() > 0.99
        seen = ids >= 0
        R, C = T[:3, :3], T[:3, 3]
        f = ids[seen]
        n_c = world.faces.normal_xyz[f] @ R
        d_c = np.einsum("fi,fi->f", n_c, (world.faces.origin_xyz[f] - C) @ R)
        rays = np.stack([u[seen], v[seen], np.ones(seen.sum())], 1) @ np.linalg.inv(CAMERA.K).T
        np.testing.assert_allclose(np.einsum("fi,fi->f", rays, n_c) / d_c, iz[seen], rtol=1e-4)
