"""The torso camera's AV1 encoder (rerun_sink._Video): its one-thread setting gives the bytes a thread pool gives."""

import numpy as np

from biplab.record import rerun_sink


def _frames(n: int = 12, h: int = 48, w: int = 64) -> list:
    """A lit scene that moves: a gradient with a bright square sliding across it."""
    y, x = np.mgrid[0:h, 0:w]
    frames = []
    for k in range(n):
        img = np.stack([x * 3, y * 4, (x + y) * 2], axis=2).astype(np.uint8)
        img[10:26, 2 + 3 * k:18 + 3 * k] = (240, 200, 40)
        frames.append(img)
    return frames


def _encode(threads: int, frames: list) -> tuple[list[bytes], list[bool]]:
    class Video(rerun_sink._Video):
        THREADS = threads

    video = Video()
    try:
        samples, keys = video.encode(frames[:5])  # two strides' worth of frames, as the sink sends them
        more, more_keys = video.encode(frames[5:])
    finally:
        video.close()
    return samples + more, keys + more_keys


def test_one_encoder_thread_gives_the_same_samples_as_several():
    frames = _frames()
    one, keys_one = _encode(1, frames)
    four, keys_four = _encode(4, frames)
    assert rerun_sink._Video.THREADS == 1
    assert len(one) == len(frames) and keys_one[0] and keys_one == keys_four
    assert one == four
