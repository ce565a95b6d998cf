"""The record command's closing summary: per-session values once per session, every column named for what it counts."""

from biplab.record.__main__ import summary_table


def test_per_session_values_are_shown_once_and_the_columns_say_what_they_count():
    rows = [dict(n_strides=n, joint=j, learn_first=20.0 + k, learn_last=5.5, execute_median=4.0, falls=7 * n,
                 objects_reached=3 * n, learn_wall_per_stride_s=0.3, execute_wall_per_stride_s=0.25)
            for n in (25, 50) for k, j in enumerate(("hip", "knee", "ankle"))]
    text = summary_table(rows)
    assert "falls (both phases)" in text and "objects reached" in text and "wall s per stride" in text
    assert "next stable state" in text and "first 10" in text and "median" in text
    for n in (25, 50):
        assert text.count(f" {7 * n}  ") == 1 and text.count(f" {3 * n}  ") == 1  # once per session
    joint_rows = [ln.split() for ln in text.splitlines() if ln.split()[1:2] in (["hip"], ["knee"], ["ankle"])]
    assert [(r[0], r[1], r[2]) for r in joint_rows] == [(str(n), j, f"{20.0 + k:.1f}") for n in (25, 50)
                                                        for k, j in enumerate(("hip", "knee", "ankle"))]


def test_the_lost_rules_resets_are_named_only_when_there_were_some():
    def rows(lost):
        return [dict(n_strides=n, joint=j, learn_first=20.0, learn_last=5.5, execute_median=4.0, falls=0,
                     objects_reached=3, learn_wall_per_stride_s=0.3, execute_wall_per_stride_s=0.25, lost=lost[n])
                for n in (25, 50) for j in ("hip", "knee", "ankle")]

    assert "Lost" not in summary_table(rows({25: 0, 50: 0}))
    last = summary_table(rows({25: 0, 50: 2})).splitlines()[-1]
    assert last.startswith("Lost") and last.endswith(": 2 in the 50-stride session")
