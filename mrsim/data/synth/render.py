"""A per-face rasteriser for the textured hall: grey image and depth from one camera pose.

For each face that faces the camera and survives frustum culling (after clipping at the near
plane), one ``cv2.warpPerspective`` maps its texture into the visible part of its bounding box.
Visibility is an inverse-depth z-buffer: on a plane, ``1/z`` is affine in the pixel coordinates
``(u, v)``, so one ``cv2.addWeighted`` gives a face's exact inverse depth over its bounding box.
Faces are drawn nearest first, so a face's texture is only warped over the rectangle where it
actually won the depth test. A face's texture level (mip) follows its on-screen texel footprint.

Pixel convention: integer pixel coordinates are pixel centres (OpenCV's); texture texel ``(s, t)``
covers the face point ``origin + (s + 0.5)/w * u + (t + 0.5)/h * v`` (level 0, ``w x h`` texels);
``cv2.pyrDown`` keeps even texels, so texel ``s`` of level ``L`` is texel ``2**L s`` of level 0.
"""

from __future__ import annotations

import numpy as np

from mrsim.data.synth.world import World
from mrsim.data.types import PinholeCamera

NEAR_M = 0.05
_MARGIN_PX = 2.0


def _clip_near(poly_cam: np.ndarray, near_m: float) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex polygon (N, 3) in camera coordinates to z >= near."""
    out = []
    n = len(poly_cam)
    for i in range(n):
        a, b = poly_cam[i], poly_cam[(i + 1) % n]
        a_in, b_in = a[2] >= near_m, b[2] >= near_m
        if a_in:
            out.append(a)
        if a_in != b_in:
            s = (near_m - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.array(out).reshape(-1, 3)


class Renderer:
    """Renders a :class:`World` through a distortion-free :class:`PinholeCamera`."""

    def __init__(self, world: World, camera: PinholeCamera, near_m: float = NEAR_M,
                 mip_bias: float = 0.0):
        if camera.is_distorted:
            raise ValueError("the synthetic renderer draws undistorted pinhole images only")
        self.world = world
        self.camera = camera
        self.near_m = near_m
        self.mip_bias = float(mip_bias)  # < 0: sharper texture levels (and more aliasing)
        self.width, self.height = int(camera.width_px), int(camera.height_px)
        self.K = camera.K
        self._K_inv = np.linalg.inv(self.K)
        faces = world.faces
        self._corners = faces.corners_xyz  # (F, 4, 3)
        self._origin, self._normal = faces.origin_xyz, faces.normal_xyz
        self._u, self._v = faces.u_xyz, faces.v_xyz
        self._u_grid = np.tile(np.arange(self.width, dtype=np.float32), (self.height, 1))
        self._v_grid = np.tile(np.arange(self.height, dtype=np.float32)[:, None], (1, self.width))
        # a face's index, to copy into the owner buffer (16 bits while they fit: less to copy)
        self._no_face = 0xFFFF if len(world.faces) < 0xFFFF else -1
        self._stamp = np.empty((self.height, self.width),
                               np.uint16 if self._no_face == 0xFFFF else np.int32)
        self._shape0 = np.array([m[0].shape for m in world.mips], dtype=np.float64)  # (F, 2)
        self._n_levels = np.array([len(m) for m in world.mips])
        fu, fv, cu, cv = camera.fu, camera.fv, camera.cu, camera.cv
        w, h, m = self.width, self.height, _MARGIN_PX
        # frustum planes a.x + b.y + c.z >= 0 in camera coordinates (left, right, top, bottom)
        self._planes = np.array(
            [[fu, 0, cu + 0.5 + m], [-fu, 0, w - 0.5 + m - cu],
             [0, fv, cv + 0.5 + m], [0, -fv, h - 0.5 + m - cv]]
        )

    def render(self, T_world_cam: np.ndarray, face_ids=None):
        """Grey uint8 (H, W) image and inverse depth float32 (H, W) (1/metres; 0 where nothing
        was drawn) seen from ``T_world_cam`` (camera: x right, y down, z forward). With
        ``face_ids=(u, v)`` (integer pixel arrays), also the index of the face seen at each of
        those pixels (int32, -1: none)."""
        import cv2

        T = np.asarray(T_world_cam, dtype=np.float64)
        R_wc, C = T[:3, :3], T[:3, 3]
        image = np.zeros((self.height, self.width), np.uint8)
        inv_depth = np.zeros((self.height, self.width), np.float32)
        # which face drew each pixel last (the nearest there): a face writes its index where it
        # writes its texture, so a pixel's entry is the face whose texture it shows
        owner = None if face_ids is None else np.full((self.height, self.width), self._no_face,
                                                      self._stamp.dtype)
        faces, polygons, boxes = self._visible_faces(R_wc, C)
        if faces.size:
            maps, levels, planes = self._face_maps(faces, polygons, R_wc, C)
            corners, nearest_iz = _polygon_set_up(polygons, boxes, planes)
            mips = self.world.mips
            for k, (f, L, box, plane, M) in enumerate(zip(
                    faces.tolist(), levels.tolist(), boxes.tolist(), planes.tolist(),
                    maps.tolist())):
                self._draw_face(mips[f][L], corners[k], box, M, plane, nearest_iz[k], image,
                                inv_depth, cv2, owner, f)
        if face_ids is None:
            return image, inv_depth
        su, sv = (np.asarray(a, np.int32).ravel() for a in face_ids)
        seen = owner[sv, su].astype(np.int32)
        seen[seen == self._no_face] = -1
        return image, inv_depth, seen

    # -- culling, clipping and per-face set-up -------------------------------------------------

    def _visible_faces(self, R_wc: np.ndarray, C: np.ndarray):
        """Indices of the faces to draw, nearest first, each one's image polygon (N_i, 2) and
        the (F, 4) pixel bounding boxes ``(x0, y0, x1, y1)`` (clipped to the image, end
        exclusive)."""
        facing = np.einsum("fi,fi->f", self._normal, C - self._origin) > 1e-9
        idx = np.flatnonzero(facing)
        corners_cam = (self._corners[idx] - C) @ R_wc  # (f, 4, 3)
        in_front = corners_cam[..., 2] >= self.near_m
        side = np.einsum("fki,pi->fkp", corners_cam, self._planes)  # (f, 4 corners, 4 planes)
        outside_some_plane = np.any(np.all(side < 0, axis=1), axis=1)
        keep = np.flatnonzero(np.any(in_front, axis=1) & ~outside_some_plane)
        # faces wholly in front of the near plane (most): projected together
        whole = in_front[keep].all(axis=1)
        hom = corners_cam[keep[whole]] @ self.K.T
        px_whole = hom[..., :2] / hom[..., 2:3]
        polygons = list(px_whole)
        lo, hi = px_whole.min(axis=1), px_whole.max(axis=1)
        nearest = corners_cam[keep[whole], :, 2].min(axis=1)
        if not whole.all():  # the others, clipped at the near plane one by one
            polygons = [None] * len(keep)
            lo_all, hi_all, near_all = (np.full((len(keep),) + a.shape[1:], np.nan)
                                        for a in (lo, hi, nearest))
            for j, px in zip(np.flatnonzero(whole).tolist(), px_whole):
                polygons[j] = px
            lo_all[whole], hi_all[whole], near_all[whole] = lo, hi, nearest
            for j in np.flatnonzero(~whole).tolist():
                poly = _clip_near(corners_cam[keep[j]], self.near_m)
                if len(poly) < 3:
                    continue
                px = poly @ self.K.T
                px = px[:, :2] / px[:, 2:3]
                polygons[j], lo_all[j], hi_all[j] = px, px.min(axis=0), px.max(axis=0)
                near_all[j] = poly[:, 2].min()
            lo, hi, nearest = lo_all, hi_all, near_all
        drawn = np.isfinite(nearest)
        lo, hi = np.where(drawn[:, None], lo, 0.0), np.where(drawn[:, None], hi, -2.0)
        boxes = np.empty((len(keep), 4), np.int64)
        boxes[:, :2] = np.maximum(np.floor(lo), 0)
        boxes[:, 2] = np.minimum(np.ceil(hi[:, 0]) + 1, self.width)
        boxes[:, 3] = np.minimum(np.ceil(hi[:, 1]) + 1, self.height)
        # not clipped away, and not entirely beside the image
        drawn &= (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        rows = np.flatnonzero(drawn)
        order = rows[np.argsort(nearest[rows], kind="stable")]
        return idx[keep[order]], [polygons[j] for j in order.tolist()], boxes[order]

    def _face_maps(self, faces: np.ndarray, polygons, R_wc: np.ndarray, C: np.ndarray):
        """Per face: the pixel->texel homography at its mip level, the level, and the plane
        ``(a, b, c)`` with ``1/z = a u + b v + c``."""
        u_c, v_c = self._u[faces] @ R_wc, self._v[faces] @ R_wc
        o_c, n_c = (self._origin[faces] - C) @ R_wc, self._normal[faces] @ R_wc
        d_c = np.sum(n_c * o_c, axis=1)  # plane n.X = d in the camera frame (d < 0: facing us)
        planes = (n_c @ self._K_inv) / d_c[:, None]
        shapes0 = self._shape0[faces]
        h0, w0 = shapes0[:, 0:1], shapes0[:, 1:2]
        A0 = np.stack([u_c / w0, v_c / h0, o_c + 0.5 * u_c / w0 + 0.5 * v_c / h0], axis=2)
        M0 = np.linalg.inv(self.K @ A0)  # pixel -> level-0 texel (homogeneous)
        # the texel footprint (texels per pixel) at each polygon's on-screen centre picks its mip
        centroid = _centroids(polygons)
        centre = np.clip(centroid, 0, [self.width - 1, self.height - 1])
        off_plane = np.einsum("fi,fi->f", planes[:, :2], centre) + planes[:, 2] <= 0
        centre[off_plane] = centroid[off_plane]
        q2 = np.einsum("fi,fi->f", M0[:, 2, :2], centre) + M0[:, 2, 2]
        footprint2 = np.abs(np.linalg.det(M0)) / np.maximum(np.abs(q2) ** 3, 1e-300)
        wanted = np.round(0.5 * np.log2(np.maximum(footprint2, 1e-18)) + self.mip_bias)
        levels = np.clip(wanted, 0, self._n_levels[faces] - 1).astype(int)
        # cv2.pyrDown keeps every second texel: level-L texel s is level-0 texel 2**L * s
        scale = 0.5 ** levels.astype(np.float64)
        maps = M0 * np.stack([scale, scale, np.ones_like(scale)], axis=1)[:, :, None]
        return maps, levels, planes.astype(np.float64)

    # -- rasterisation -------------------------------------------------------------------------

    def _draw_face(self, tex, corners16, box, M_tex_from_px, plane, nearest_iz, image,
                   inv_depth, cv2, owner=None, face: int = -1) -> None:
        """Draw one face where it is nearer than what is drawn: ``corners16`` its polygon in
        1/16 pixels from the box corner, ``nearest_iz`` the plane's largest 1/z over it."""
        x0, y0, x1, y1 = box
        zb = inv_depth[y0:y1, x0:x1]
        zb_min, zb_max = cv2.minMaxLoc(zb)[:2]
        if zb_min >= nearest_iz:  # everything there is already nearer: hidden
            return
        a, b, c = plane
        iz = cv2.addWeighted(self._u_grid[y0:y1, x0:x1], a, self._v_grid[y0:y1, x0:x1], b, c)
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(mask, corners16, 255, cv2.LINE_8, 4)
        if zb_max > 0:  # something is drawn there already: keep only where this face is nearer
            cv2.bitwise_and(mask, cv2.compare(iz, zb, cv2.CMP_GT), dst=mask)
        bx, by, bw, bh = cv2.boundingRect(mask)
        if bw == 0:
            return
        X, Y = x0 + bx, y0 + by
        # the same map, from pixels of the (X, Y) sub-rectangle: column 2 += col 0 X + col 1 Y
        M = np.array([[m0, m1, m2 + (m0 * X + m1 * Y)] for m0, m1, m2 in M_tex_from_px])
        warped = cv2.warpPerspective(
            tex, M, (bw, bh), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        sub = mask[by : by + bh, bx : bx + bw]
        cv2.copyTo(warped, sub, image[Y : Y + bh, X : X + bw])
        cv2.copyTo(iz[by : by + bh, bx : bx + bw], sub, zb[by : by + bh, bx : bx + bw])
        if owner is not None:
            stamp = self._stamp[:bh, :bw]
            stamp.fill(face)
            cv2.copyTo(stamp, sub, owner[Y : Y + bh, X : X + bw])


def _centroids(polygons) -> np.ndarray:
    """(F, 2) vertex means; the quadrilaterals (most) together (the same sums in the same
    order as one at a time)."""
    quads = [k for k, p in enumerate(polygons) if len(p) == 4]
    out = np.empty((len(polygons), 2))
    if quads:
        out[quads] = np.stack([polygons[k] for k in quads]).mean(axis=1)
    for k, p in enumerate(polygons):
        if len(p) != 4:
            out[k] = p.mean(axis=0)
    return out


def _polygon_set_up(polygons, boxes: np.ndarray, planes: np.ndarray):
    """Per face: its polygon in 1/16 pixels from its box corner (int32, for
    ``cv2.fillConvexPoly``) and the plane's largest ``1/z`` over the polygon (at a vertex).
    Computed for all faces at once, with the per-face arithmetic: polygons are padded to one
    vertex count with copies of their first vertex, which changes neither."""
    n_vertices = [len(p) for p in polygons]
    v_max = max(n_vertices)
    padded = np.empty((len(polygons), v_max, 2))
    for k, (p, n) in enumerate(zip(polygons, n_vertices)):
        padded[k, :n] = p
        padded[k, n:] = p[0]
    corners16 = np.round((padded - boxes[:, None, :2]) * 16).astype(np.int32)
    nearest_iz = (padded @ planes[:, :2, None])[..., 0].max(axis=1) + planes[:, 2]
    return ([c[:n] for c, n in zip(corners16, n_vertices)], nearest_iz.tolist())
