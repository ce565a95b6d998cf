"""Turn a database of the current schema into an older version's layout, for the upgrade tests.

Each entry undoes one of ``biplab.record.schema.UPGRADES`` (the upgrade from that version to the next); a new schema
version adds its inverse here, and every upgrade test that starts from an older file follows.
"""

from biplab.record.schema import SCHEMA_VERSION, UPGRADES

DOWNGRADES = {
    1: ["ALTER TABLE runs DROP COLUMN rrd_path", "DROP TABLE checkpoints"],
    2: ["DROP TABLE events"],
    3: ["ALTER TABLE episodes DROP COLUMN stuck_moves", "ALTER TABLE episodes DROP COLUMN end_reason",
        "ALTER TABLE episodes DROP COLUMN sim_start_s"],
    4: ["ALTER TABLE gait DROP COLUMN contact", "ALTER TABLE gait DROP COLUMN contact_s",
        "ALTER TABLE gait DROP COLUMN lost"],
}
assert set(DOWNGRADES) == set(UPGRADES), "every upgrade needs its inverse here"


def downgrade(con, version: int) -> None:
    """Give the open (writable) connection's database the layout and version number of schema ``version``."""
    for v in range(SCHEMA_VERSION - 1, version - 1, -1):
        for statement in DOWNGRADES[v]:
            con.execute(statement)
    con.execute(f"UPDATE meta SET value = '{version}' WHERE key = 'schema_version'")
