"""Regenerate the talker's face poster, ``armear_jax/data/talker_face.png``.

    python -m studies.make_talker_poster      # needs scikit-image

The paper mounted a printed face on a loudspeaker. We use the face of `skimage.data.astronaut()`
(Eileen Collins, a NASA photograph in the public domain), cropped to 3:4 around the face (MediaPipe finds
it at the crop centre), about life size on the 21 x 28 cm poster.
"""

from pathlib import Path

import numpy as np


def main() -> int:
    import skimage.data
    from PIL import Image

    image = skimage.data.astronaut()[18:218, 150:300]  # 150 x 200 px (3:4), the face centred, 2/3 of the width
    out = Path(__file__).resolve().parents[1] / "armear_jax" / "data" / "talker_face.png"
    Image.fromarray(np.ascontiguousarray(image)).save(out, optimize=True)
    print(f"wrote {out} ({out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
