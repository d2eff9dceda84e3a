"""The baseline of ``bench/cold.py``: a plain SIFT script for the pose of panorama B in A's frame.

OpenCV decodes both images, SIFT runs on the whole equirectangular grey image (as decoded, or at most
``--width`` wide: 1024 is the size ``gpr`` measures its features at), Lowe's ratio test (0.8) keeps matches, their pixels become unit bearings and
an upright RANSAC (``gprcli.geometry.upright.ransac_upright``, numpy only) gives the yaw and the direction of
B. No crops, no layouts, no network, no verification: what a user could write in an afternoon.

``python bench/plain_sift.py A B [--width 1024]`` prints the rotation (deg), the direction and the inliers.
"""

from __future__ import annotations

import argparse
import math

import cv2
import numpy as np

from gprcli.geometry.upright import ransac_upright


def features(path: str, width: int):
    image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if width and image.shape[1] > width:
        image = cv2.resize(image, (width, width // 2), interpolation=cv2.INTER_AREA)
    keypoints, descriptors = cv2.SIFT_create().detectAndCompute(image, None)
    h, w = image.shape
    pts = np.array([k.pt for k in keypoints], dtype=np.float64)
    lon = ((pts[:, 0] + 0.5) / w - 0.5) * 2.0 * math.pi
    lat = (0.5 - (pts[:, 1] + 0.5) / h) * math.pi
    bearings = np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], axis=1)
    return bearings, descriptors, w


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--width", type=int, default=0, help="at most this wide (0: as decoded)")
    args = parser.parse_args()
    (bear_a, desc_a, width), (bear_b, desc_b, _) = features(args.a, args.width), features(args.b, args.width)
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(desc_a, desc_b, k=2)
    good = [m[0] for m in knn if len(m) == 2 and m[0].distance < 0.8 * m[1].distance]
    ia = np.array([m.queryIdx for m in good])
    ib = np.array([m.trainIdx for m in good])
    result = ransac_upright(bear_a[ia], bear_b[ib], threshold=math.radians(2.0 * 360.0 / width), seed=0)
    print(f"rotation {math.degrees(result.theta):.2f} deg, direction {math.degrees(result.phi):.2f} deg, "
          f"{int(result.inliers.sum())} of {len(good)} matches")


if __name__ == "__main__":
    main()
