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
        ids = None
        if face_ids is not None:
            su, sv = (np.asarray(a, np.int32).ravel() for a in face_ids)
            order = np.argsort(sv, kind="stable")  # by row: a face's rows are one slice
            ids = (su[order], sv[order], np.full(su.shape, -1, np.int32))
        faces, polygons = self._visible_faces(R_wc, C)
        if faces.size:
            maps, levels, planes = self._face_maps(faces, polygons, R_wc, C)
            for k, f in enumerate(faces):
                tex = self.world.mips[f][levels[k]]
                px, box = polygons[k]
                self._draw_face(tex, px, box, maps[k], planes[k], image, inv_depth, cv2,
                                ids, int(f))
        if ids is None:
            return image, inv_depth
        out = np.empty_like(ids[2])
        out[order] = ids[2]
        return image, inv_depth, out

    # -- culling, clipping and per-face set-up -------------------------------------------------

    def _visible_faces(self, R_wc: np.ndarray, C: np.ndarray):
        """Indices of the faces to draw, nearest first, and for each its image polygon (N_i, 2)
        with its pixel bounding box ``(x0, y0, x1, y1)`` (clipped to the image, end exclusive)."""
        facing = np.einsum("fi,fi->f", self._normal, C - self._origin) > 1e-9
        idx = np.flatnonzero(facing)
        corners_cam = (self._corners[idx] - C) @ R_wc  # (f, 4, 3)
        in_front = corners_cam[..., 2] >= self.near_m
        side = np.einsum("fki,pi->fkp", corners_cam, self._planes)  # (f, 4 corners, 4 planes)
        outside_some_plane = np.any(np.all(side < 0, axis=1), axis=1)
        keep = np.flatnonzero(np.any(in_front, axis=1) & ~outside_some_plane)
        nearest, faces, polygons = [], [], []
        for j in keep:
            poly = corners_cam[j]
            if not in_front[j].all():
                poly = _clip_near(poly, self.near_m)
                if len(poly) < 3:
                    continue
            px = poly @ self.K.T
            px = px[:, :2] / px[:, 2:3]
            lo, hi = px.min(axis=0), px.max(axis=0)
            x0, y0 = max(int(np.floor(lo[0])), 0), max(int(np.floor(lo[1])), 0)
            x1 = min(int(np.ceil(hi[0])) + 1, self.width)
            y1 = min(int(np.ceil(hi[1])) + 1, self.height)
            if x1 <= x0 or y1 <= y0:  # entirely beside the image
                continue
            nearest.append(poly[:, 2].min())
            faces.append(idx[j])
            polygons.append((px, (x0, y0, x1, y1)))
        order = np.argsort(nearest, kind="stable")
        return np.asarray(faces, dtype=int)[order], [polygons[k] for k in order]

    def _face_maps(self, faces: np.ndarray, polygons, R_wc: np.ndarray, C: np.ndarray):
        """Per face: the pixel->texel homography at its mip level, the level, and the plane
        ``(a, b, c)`` with ``1/z = a u + b v + c``."""
        u_c, v_c = self._u[faces] @ R_wc, self._v[faces] @ R_wc
        o_c, n_c = (self._origin[faces] - C) @ R_wc, self._normal[faces] @ R_wc
        d_c = np.sum(n_c * o_c, axis=1)  # plane n.X = d in the camera frame (d < 0: facing us)
        planes = (n_c @ self._K_inv) / d_c[:, None]
        shapes0 = np.array([self.world.mips[f][0].shape for f in faces], dtype=np.float64)
        h0, w0 = shapes0[:, 0:1], shapes0[:, 1:2]
        A0 = np.stack([u_c / w0, v_c / h0, o_c + 0.5 * u_c / w0 + 0.5 * v_c / h0], axis=2)
        M0 = np.linalg.inv(self.K @ A0)  # pixel -> level-0 texel (homogeneous)
        # the texel footprint (texels per pixel) at each polygon's on-screen centre picks its mip
        centroid = np.array([p.mean(axis=0) for p, _ in polygons])
        centre = np.clip(centroid, 0, [self.width - 1, self.height - 1])
        off_plane = np.einsum("fi,fi->f", planes[:, :2], centre) + planes[:, 2] <= 0
        centre[off_plane] = centroid[off_plane]
        q2 = np.einsum("fi,fi->f", M0[:, 2, :2], centre) + M0[:, 2, 2]
        footprint2 = np.abs(np.linalg.det(M0)) / np.maximum(np.abs(q2) ** 3, 1e-300)
        wanted = np.round(0.5 * np.log2(np.maximum(footprint2, 1e-18)) + self.mip_bias)
        levels = np.array([int(np.clip(L, 0, len(self.world.mips[f]) - 1))
                           for L, f in zip(wanted, faces)])
        # cv2.pyrDown keeps every second texel: level-L texel s is level-0 texel 2**L * s
        scale = 0.5 ** levels.astype(np.float64)
        maps = M0 * np.stack([scale, scale, np.ones_like(scale)], axis=1)[:, :, None]
        return maps, levels, planes.astype(np.float64)

    # -- rasterisation -------------------------------------------------------------------------

    def _draw_face(self, tex, poly_px, box, M_tex_from_px, plane, image, inv_depth, cv2,
                   ids=None, face: int = -1) -> None:
        x0, y0, x1, y1 = box
        a, b, c = plane.tolist()
        zb = inv_depth[y0:y1, x0:x1]
        # the plane's largest 1/z over the polygon (at a vertex); max(x) + c == max(x + c)
        nearest_iz = float((poly_px @ plane[:2]).max()) + c
        zb_min, zb_max = cv2.minMaxLoc(zb)[:2]
        if zb_min >= nearest_iz:  # everything there is already nearer: hidden
            return
        iz = cv2.addWeighted(self._u_grid[y0:y1, x0:x1], a, self._v_grid[y0:y1, x0:x1], b, c)
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        pts = np.round((poly_px - (x0, y0)) * 16).astype(np.int32)
        cv2.fillConvexPoly(mask, pts, 255, cv2.LINE_8, 4)
        if zb_max > 0:  # something is drawn there already: keep only where this face is nearer
            cv2.bitwise_and(mask, cv2.compare(iz, zb, cv2.CMP_GT), dst=mask)
        bx, by, bw, bh = cv2.boundingRect(mask)
        if bw == 0:
            return
        X, Y = x0 + bx, y0 + by
        # the same map, from pixels of the (X, Y) sub-rectangle: column 2 += col 0 X + col 1 Y
        M = np.array([[m0, m1, m2 + (m0 * X + m1 * Y)]
                      for m0, m1, m2 in M_tex_from_px.tolist()])
        warped = cv2.warpPerspective(
            tex, M, (bw, bh), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        sub = mask[by : by + bh, bx : bx + bw]
        cv2.copyTo(warped, sub, image[Y : Y + bh, X : X + bw])
        cv2.copyTo(iz[by : by + bh, bx : bx + bw], sub, zb[by : by + bh, bx : bx + bw])
        if ids is not None:  # the sample pixels (sorted by row) this face now covers
            su, sv, out = ids
            lo, hi = np.searchsorted(sv, (Y, Y + bh))
            u = su[lo:hi]
            inside = np.flatnonzero((u >= X) & (u < X + bw))
            if inside.size:
                hit = sub[sv[lo:hi][inside] - Y, u[inside] - X] > 0
                out[lo + inside[hit]] = face
