"""A campaign: families of seeded scenario variations, runs per family, a sweep seed, a control law and a time
limit, read from a TOML file (configs/campaigns/*.toml). `load_campaign(path)` validates it (a bad file is a
ConfigError naming the file and the key) and `campaign_jobs(spec)` lists its runs, one harness.inproc.Job each.

    [campaign]
    name = "quick"             # optional: the file's stem
    seed = 31                  # the sweep seed of every family (one may give its own)
    law = "sdre_hosmc"         # optional: control.toml's law
    time_limit_s = 900.0       # optional: each scenario's own
    families_file = "../scenarios/families.toml"   # optional: where named families are looked up

    [families.nominal]         # a family of configs/scenarios/families.toml, by name ...
    runs = 10
    [families.mine]            # ... or any base scenario and sweep ranges (paths relative to this file)
    scenario = "../scenarios/dock.toml"
    sweep = "../scenarios/sweep.toml"
    runs = 5
    start = 0                  # optional: the first variation index
    seed = 40                  # optional: this family's sweep seed
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from configs.control import LAWS
from configs.schema import CONFIG_DIR, ConfigError, Table, read_toml
from harness.families import DEFAULT_FAMILIES, load_families
from harness.inproc import Job

__all__ = ["CAMPAIGN_DIR", "CampaignSpec", "FamilySpec", "campaign_jobs", "load_campaign"]

CAMPAIGN_DIR = CONFIG_DIR / "campaigns"


@dataclass(frozen=True)
class FamilySpec:
    name: str
    scenario: Path
    sweep: Path
    runs: int
    start: int
    seed: int


@dataclass(frozen=True)
class CampaignSpec:
    name: str
    path: Path
    families: tuple[FamilySpec, ...]
    law: str | None = None
    time_limit_s: float | None = None

    @property
    def runs(self) -> int:
        return sum(f.runs for f in self.families)


def load_campaign(path: Path | str) -> CampaignSpec:
    """The campaign in a TOML file; ConfigError (file and key) on anything missing, misspelt or out of range."""
    path = Path(path)
    root = Table(read_toml(path), path)
    c = root.table("campaign")
    name = c.string("name", default=path.stem)
    seed = c.integer("seed", 0, 2**31 - 1)
    law = c.string("law", LAWS) if c.has("law") else None
    limit = c.number("time_limit_s", 1.0, 86400.0) if c.has("time_limit_s") else None
    fam_file = (path.parent / c.string("families_file")).resolve() if c.has("families_file") else DEFAULT_FAMILIES
    c.finish()
    fams = root.table("families")
    named: dict[str, tuple[Path, Path]] | None = None
    out: list[FamilySpec] = []
    for fname in list(fams.data):
        t = fams.table(fname)
        if t.has("scenario") or t.has("sweep"):
            pair = ((path.parent / t.string("scenario")).resolve(), (path.parent / t.string("sweep")).resolve())
            for p, key in zip(pair, ("scenario", "sweep")):
                if not p.is_file():
                    raise ConfigError(path, t.key(key), f"{p} not found")
        else:
            if named is None:
                named = load_families(fam_file)
            if fname not in named:
                raise ConfigError(path, fams.key(fname), f"no family {fname!r} in {fam_file} (give scenario and "
                                  f"sweep, or one of {', '.join(named)})")
            pair = named[fname]
        out.append(FamilySpec(fname, pair[0], pair[1], t.integer("runs", 1, 1_000_000),
                              t.integer("start", 0, 10**9, default=0), t.integer("seed", 0, 2**31 - 1, default=seed)))
        t.finish()
    fams.finish()
    root.finish()
    if not out:
        raise ConfigError(path, "families", "a campaign needs at least one family")
    return CampaignSpec(name, path, tuple(out), law, limit)


def campaign_jobs(spec: CampaignSpec) -> list[Job]:
    """Every run of the campaign, family by family, in variation order."""
    return [Job(f.name, f.seed, i, str(f.scenario), str(f.sweep), spec.law, spec.time_limit_s)
            for f in spec.families for i in range(f.start, f.start + f.runs)]
