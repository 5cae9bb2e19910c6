"""Writes mediapipe_2d.csv: MediaPipe Pose's 2D limb joints on every frame of sports2d-walk.

Evaluation only: MediaPipe is never a dependency of ecpf. Run it in a virtual environment
outside the repository:

    python3 -m venv /tmp/mp && /tmp/mp/bin/pip install mediapipe==0.10.21
    /tmp/mp/bin/python data/real/sports2d-walk/reference/make_mediapipe_2d.py

It uses the `full` pose landmark model that ships in the wheel (model_complexity=1), in video
mode (landmarks tracked and smoothed from frame to frame). The output has one row per frame and
joint: `frame,joint,x_px,y_px,visibility`, the joint names of the ecpf sequence format (the
person's own left and right), pixels of the stored frame (origin at the top-left corner).
"""

import csv
import os
import sys

import mediapipe as mp
import numpy as np
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
TAKE = os.path.dirname(HERE)

# MediaPipe Pose landmark index of each limb joint of the ecpf format.
JOINTS = {
    "l_shoulder": 11,
    "r_shoulder": 12,
    "l_elbow": 13,
    "r_elbow": 14,
    "l_wrist": 15,
    "r_wrist": 16,
    "l_hip": 23,
    "r_hip": 24,
    "l_knee": 25,
    "r_knee": 26,
    "l_ankle": 27,
    "r_ankle": 28,
}


def main():
    frames = sorted(f for f in os.listdir(os.path.join(TAKE, "cam1")) if f.endswith(".jpg"))
    out_path = os.path.join(HERE, "mediapipe_2d.csv")
    rows = []
    with mp.solutions.pose.Pose(
        static_image_mode=False, model_complexity=1, smooth_landmarks=True
    ) as pose:
        for name in frames:
            number = int(os.path.splitext(name)[0])
            image = np.asarray(Image.open(os.path.join(TAKE, "cam1", name)).convert("RGB"))
            height, width = image.shape[:2]
            result = pose.process(image)
            if result.pose_landmarks is None:
                continue
            marks = result.pose_landmarks.landmark
            for joint, index in JOINTS.items():
                m = marks[index]
                rows.append(
                    (number, joint, f"{m.x * width:.2f}", f"{m.y * height:.2f}", f"{m.visibility:.3f}")
                )
    with open(out_path + ".tmp", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "joint", "x_px", "y_px", "visibility"])
        w.writerows(rows)
    os.replace(out_path + ".tmp", out_path)
    print(f"wrote {len(rows)} rows for {len({r[0] for r in rows})} of {len(frames)} frames", file=sys.stderr)


if __name__ == "__main__":
    main()
