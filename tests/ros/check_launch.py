"""Static check of launch_py/risk_guidance.launch.py (the `launch` package is not installable
here): every executable it starts is a [[bin]] of Cargo.toml, every file it names exists, every
node name has a section in config/params.yaml, and every parameter it sets is one the nodes read
(declared in config/params.yaml for that node or for /**)."""

import ast
import re
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch_py" / "risk_guidance.launch.py"
failures = []


def check(cond, what):
    print(("  ok   " if cond else "  FAIL ") + what)
    if not cond:
        failures.append(what)


tree = ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))
bins = set(re.findall(r'\[\[bin\]\]\s*name\s*=\s*"([^"]+)"', (ROOT / "Cargo.toml").read_text()))
params = yaml.safe_load((ROOT / "config" / "params.yaml").read_text())


def const_str(node):
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def joined_path(node):
    """os.path.join(ROOT, 'a', 'b') with ROOT the repository -> Path."""
    if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "join":
        parts = [const_str(a) for a in node.args[1:]]
        if all(parts) and isinstance(node.args[0], ast.Name) and node.args[0].id == "ROOT":
            return ROOT.joinpath(*parts)
    return None


# Launch arguments with file defaults.
declared = {}
for call in ast.walk(tree):
    if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "DeclareLaunchArgument":
        name = const_str(call.args[0])
        default = next((k.value for k in call.keywords if k.arg == "default_value"), None)
        declared[name] = default
        p = joined_path(default) if default is not None else None
        if p is not None and name != "bin_dir":
            check(p.exists(), f"launch argument {name}: default {p.relative_to(ROOT)} exists")
for needed in ("params_file", "dem", "namespace"):
    check(needed in declared, f"launch argument {needed} is declared")

# The overrides dict and the nodes.
overrides, bridge_overrides = {}, {}
for a in ast.walk(tree):
    if isinstance(a, ast.Assign) and isinstance(a.value, ast.Dict) and getattr(a.targets[0], "id", "") == "overrides":
        overrides = {const_str(k): v for k, v in zip(a.value.keys, a.value.values)}
    if isinstance(a, ast.Assign) and isinstance(a.value, ast.Dict) and getattr(a.targets[0], "id", "") == "bridge_overrides":
        bridge_overrides = {const_str(k): v for k, v in zip(a.value.keys, a.value.values)}
nodes = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") == "Node"]
check(len(nodes) == 3, f"three nodes are launched, the bridge on with_bridge ({len(nodes)})")
for n in nodes:
    kw = {k.arg: k.value for k in n.keywords}
    exe = kw.get("executable")
    exe_name = const_str(exe.args[0].elts[-1]) if isinstance(exe, ast.Call) else const_str(exe)
    check(exe_name in bins, f"executable {exe_name} is a [[bin]] of Cargo.toml")
    name = const_str(kw.get("name"))
    check(name == exe_name, f"node name {name} matches its executable")
    check(name in params, f"config/params.yaml has a section for {name}")
    known = set(params.get("/**", {}).get("ros__parameters", {})) | set(params.get(name, {}).get("ros__parameters", {}))
    extra = bridge_overrides if name == "mavlink_bridge" else {}
    for key in list(overrides) + list(extra):
        check(key in known, f"{name}: parameter {key} set by the launch file is one the node reads")
    plist = kw.get("parameters")
    check(isinstance(plist, ast.List) and any(getattr(e, "id", "") == "params_file" for e in plist.elts),
          f"{name} gets the params file")
    check("namespace" in kw, f"{name} takes the namespace argument")
if failures:
    sys.exit(f"{len(failures)} launch check(s) failed")
print("launch file: all checks passed")
