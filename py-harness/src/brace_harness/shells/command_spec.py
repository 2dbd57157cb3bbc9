"""The service's command message as its `config` reply describes it (key `"command"`), and the
output names the harness records for it.

    "command": {"tuple": "(Int64 stamp_ns, UInt64 seq, list[str] name, list[float] effort, ...)",
                "fields": [{"name": "stamp_ns", "type": "Int64"}, {"name": "seq", "type": "UInt64"},
                           {"name": "name", "type": "list[str]"},
                           {"name": "effort", "variable": "tau", "type": "list[float]", "joints": "physical"},
                           {"name": "h", "variable": "h", "type": "float"}, ...,
                           {"name": "saturated", "variable": "saturated", "type": "list[str]", "joints": "physical"},
                           {"name": "status", "variable": "status", "type": "str"}]}

The fields after `name` that carry a `variable` are the controller's outputs in the FMU's order. A
field with `"joints": "physical"` stands for `<variable>.<joint>` of every joint of the config's
`joints`, `"virtual"` of its `virtual_joints`; a plain field for `<variable>`. How each type becomes
the recorded number (the FMU's value of that variable):

- `list[float]` (per joint), `float` and the integer types: the numbers;
- `list[str]` (per joint): the names of the joints whose Boolean is set, so 1.0 for those, else 0.0;
- `bool`: 0.0 or 1.0;
- `str`: an enumeration item, recorded as its 1-based number (items from the config's variable
  table, `{"enumeration": [...]}`; `status` is ok, safety_active, failed, task_degraded,
  observer_limited).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..outputs import STATUS_ITEMS

#: The fields every command starts with (the state's stamp and sequence number, the joints).
HEAD = (("stamp_ns", "Int64"), ("seq", "UInt64"), ("name", "list[str]"))
#: zenoh-ext scalar types a field may have.
NUMBERS = ("Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64", "Float32", "float", "bool")
SCALAR_TYPES = (*NUMBERS, "str")
LIST_TYPES = tuple(f"list[{t}]" for t in ("float", "str", "Float32", "Int32", "Int64", "UInt32", "UInt64", "bool"))


class CommandSpecError(ValueError):
    """The config's command description is missing or not one the harness can read."""


@dataclass(frozen=True)
class CommandField:
    """One field of the command tuple."""

    name: str
    type: str
    #: The controller variable it carries (None for the head and for fields the harness skips).
    variable: str | None = None
    #: The joint names it has one entry for (a per-joint field), else None.
    joints: tuple[str, ...] | None = None
    #: Enumeration items of a `str` field, numbered from 1.
    items: tuple[str, ...] = ()

    def output_names(self) -> list[str]:
        """The recorded names this field fills, in order."""
        if self.variable is None:
            return []
        if self.joints is None:
            return [self.variable]
        return [f"{self.variable}.{j}" for j in self.joints]


def enumeration_items(config: dict[str, Any], variable: str) -> tuple[str, ...]:
    """The items of enumeration `variable` from the config's variable table."""
    for v in config.get("variables") or []:
        if isinstance(v, dict) and v.get("name") == variable:
            kind = v.get("type")
            if isinstance(kind, dict) and isinstance(kind.get("enumeration"), list):
                return tuple(str(item) for item in kind["enumeration"])
    if variable == "status":
        return STATUS_ITEMS
    raise CommandSpecError(f"command field of variable '{variable}' is a str, but the config declares no enumeration '{variable}'")


@dataclass(frozen=True)
class CommandSpec:
    """The command's fields, and the output names they give, in order."""

    fields: tuple[CommandField, ...]
    joints: tuple[str, ...]
    virtual_joints: tuple[str, ...]

    @property
    def output_names(self) -> list[str]:
        return [name for f in self.fields for name in f.output_names()]

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> CommandSpec:
        joints = tuple(str(j) for j in config.get("joints") or [])
        virtual = tuple(str(j) for j in config.get("virtual_joints") or [])
        command = config.get("command")
        if not isinstance(command, dict) or not isinstance(command.get("fields"), list):
            raise CommandSpecError("the config reply has no 'command' description with 'fields' (a brace-service older than this harness?)")
        fields: list[CommandField] = []
        for i, raw in enumerate(command["fields"]):
            if not isinstance(raw, dict) or not isinstance(raw.get("name"), str) or not isinstance(raw.get("type"), str):
                raise CommandSpecError(f"command.fields[{i}]: expected an object with 'name' and 'type', got {raw!r}")
            name, kind, variable, extent = raw["name"], raw["type"], raw.get("variable"), raw.get("joints")
            if kind not in SCALAR_TYPES and kind not in LIST_TYPES:
                raise CommandSpecError(f"command field '{name}': type '{kind}' is not a zenoh-ext type the harness reads")
            if i < len(HEAD):
                if (name, kind) != HEAD[i] or variable is not None:
                    raise CommandSpecError(f"command.fields[{i}] is '{kind} {name}', expected '{HEAD[i][1]} {HEAD[i][0]}'")
                fields.append(CommandField(name, kind))
                continue
            if variable is not None and not isinstance(variable, str):
                raise CommandSpecError(f"command field '{name}': 'variable' must be a string")
            of: tuple[str, ...] | None
            if extent is None:
                of = None
            elif extent == "physical":
                of = joints
            elif extent == "virtual":
                of = virtual
            else:
                raise CommandSpecError(f"command field '{name}': joints '{extent}', expected 'physical' or 'virtual'")
            listed = kind in LIST_TYPES
            if variable is not None and listed != (of is not None):
                raise CommandSpecError(f"command field '{name}' ({kind}): a list must name its joints and only a list may")
            items = enumeration_items(config, variable) if variable is not None and kind == "str" else ()
            fields.append(CommandField(name, kind, variable, of, items))
        if len(fields) < len(HEAD):
            raise CommandSpecError(f"command has {len(fields)} fields, fewer than the head {', '.join(n for n, _ in HEAD)}")
        return cls(tuple(fields), joints, virtual)
