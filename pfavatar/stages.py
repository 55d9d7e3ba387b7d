"""The stage table: one row per workflow rule, the one place that says what each rule reads.

A row names the rule, which is also its entry point (`python -m pfavatar.entry.<entry>`) and its
output folder under results/; its own config section (the `--params` of its entry point, whose
dataclass `pfavatar.sections` names); every config section it reads, each per subject (defaults
<- profile <- subject <- variant) or global (the section as written: a rule shared by subjects);
and the stages whose outputs it reads. The rules take their tracked digests and their config
JSON from here (`pfavatar.tracking`), the ablation variants their routing (`pfavatar.variants`);
tests/workflow/test_stage_table.py checks every rule of the workflow against its row.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pfavatar.sections import SECTIONS, section_class

Scope = Literal["subject", "global"]
SUBJECT: Scope = "subject"
GLOBAL: Scope = "global"
# What an ablation variant does to a stage: "copy" runs it again under variants/<variant>/ where the
# variant's settings differ; "named" outputs are named by their settings (a variant's own settings
# get their own folder); "shared" stages are never changed by a variant.
Variant = Literal["copy", "named", "shared"]


@dataclass(frozen=True)
class Stage:
    name: str  # the rule (and its variant copy `<name>_variant`)
    config: str | None  # its own config section (the entry point's --params); None: it has none
    reads: dict[str, Scope] = field(default_factory=dict)  # every section it is handed, tracked by digest
    upstream: tuple[str, ...] = ()  # the stages whose outputs it reads
    folder: str = ""  # output folder under results/ ("" = the name)
    entry: str = ""  # module under pfavatar.entry ("" = the name)
    variant: Variant = "shared"  # what an ablation variant does to it

    def __post_init__(self):
        object.__setattr__(self, "folder", self.folder or self.name)
        object.__setattr__(self, "entry", self.entry or self.name)
        unknown = sorted(set(self.reads) - set(SECTIONS))
        if unknown:
            raise ValueError(f"stage {self.name}: unknown config section {unknown[0]!r}")
        if self.config is not None and self.config not in self.reads:
            raise ValueError(f"stage {self.name}: its own section {self.config!r} is not among the sections it reads")

    @property
    def config_class(self) -> type | None:
        return section_class(self.config) if self.config else None


def _rows(*rows: Stage) -> dict[str, Stage]:
    table = {row.name: row for row in rows}
    for row in rows:
        for up in row.upstream:
            if up not in table:
                raise ValueError(f"stage {row.name}: unknown upstream stage {up!r}")
    return table


S, G = SUBJECT, GLOBAL
_PREPROCESSING = ("ingest", "segment", "pose", "crops", "captions")

# In workflow order. The user-facing target avatar/<subject> names the finished-avatar stage, whose
# own section is `render` (what its renders and exports are).
STAGES: dict[str, Stage] = _rows(
    Stage("synth", "synth", {"synth": S}, folder="data/synth"),
    Stage("prior_poses", "body", {"body": G}, variant="named"),
    Stage("ingest", "ingest", {"ingest": S}, ("synth",)),
    Stage("segment", "segment", {"segment": S}, ("ingest",)),
    Stage("pose", "pose", {"pose": S}, ("ingest", "segment")),
    Stage("crops", "crops", {"crops": S}, ("ingest", "segment", "pose")),
    Stage("captions", "captions", {"captions": S}, ("ingest", "pose", "crops")),
    Stage("prep", None, {}, _PREPROCESSING),
    Stage("priors", "priors", {"priors": S, "diffusion": S}, ("prior_poses",), variant="named"),
    Stage("controlbooth", "controlbooth", {"controlbooth": S, "diffusion": S, "body": G}, ("prep", "priors"), variant="copy"),
    Stage("bodyfit", "bodyfit", {"bodyfit": S, "body": S}, ("prep", "synth"), variant="copy"),
    Stage("boothavatar", "boothavatar", {"boothavatar": S, "nerf": S, "body": S, "diffusion": S},
          ("prep", "bodyfit", "controlbooth"), variant="copy"),
    Stage("avatar", "render", {"render": S, "nerf": S, "body": S, "evaluate": S},
          ("boothavatar", "prep", "bodyfit", "controlbooth", "synth"), variant="copy"),
    Stage("evaluate_samples", "evaluate", {"evaluate": S, "controlbooth": S, "diffusion": S, "body": G},
          ("controlbooth", "prep"), folder="evaluate/samples", variant="copy"),
    Stage("evaluate_avatar", "evaluate", {"evaluate": S, "body": S}, ("avatar", "prep", "synth"),
          folder="evaluate/avatar", variant="copy"),
    Stage("variant", None, {}, ("evaluate_samples", "evaluate_avatar"), folder="variants"),
    Stage("bench", None, {}, ("avatar", "bodyfit")),
    Stage("tables", None, {}, ("variant",)),
    Stage("tryon", "tryon", {"tryon": S, "boothavatar": S, "nerf": S, "body": S, "diffusion": S, "render": S},
          ("boothavatar", "prep", "controlbooth", "synth")),
    Stage("animate", "animate", {"animate": S, "nerf": S, "body": S}, ("avatar",)),
    Stage("synth_video", "synth_video", {"synth_video": S}, ("synth",), folder="data/synth_video"),
    Stage("reenact", "reenact", {"reenact": S, "nerf": S, "body": S}, ("avatar",)),
)

# The stages an ablation variant runs again (where its settings differ), in workflow order.
VARIANT_STAGES: tuple[str, ...] = tuple(name for name, row in STAGES.items() if row.variant == "copy")


def upstream_closure(stage: str, table: dict[str, Stage] | None = None) -> tuple[str, ...]:
    """`stage` and every stage upstream of it, each once, upstream first."""
    table = table or STAGES
    out: dict[str, None] = {}

    def visit(name: str) -> None:
        for up in table[name].upstream:
            visit(up)
        out.setdefault(name)

    visit(stage)
    return tuple(out)


def variant_sections(table: dict[str, Stage] | None = None) -> tuple[str, ...]:
    """The sections a variant may change: those the copied stages and their upstream stages read per
    subject, less any that one of them reads globally (that stage would not see the change) or that
    a shared stage reads (preprocessing and the synthetic album are the same for every variant)."""
    table = table or STAGES
    ran = [table[n] for n in dict.fromkeys(n for v in table.values() if v.variant == "copy" for n in upstream_closure(v.name, table))]
    per_subject = {s for row in ran if row.variant != "shared" for s, scope in row.reads.items() if scope == SUBJECT}
    fixed = {s for row in ran for s, scope in row.reads.items() if scope == GLOBAL or row.variant == "shared"}
    return tuple(s for s in SECTIONS if s in per_subject - fixed)
