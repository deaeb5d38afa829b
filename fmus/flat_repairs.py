"""What pymoca 0.12's flattening loses of a model, put back before its CasADi back end
reads the flat class.

- A package constant used in an expression ('2*Units.pi*f') stays a reference to
  'P.Units.pi' that the back end cannot find: the flat class gets it as its own constant
  (MLS 5.6: package constants are part of the flat model).
- A component declared with a short-class type ('input Torque tau "load"', with
  'type Torque = Real(unit="N.m")') loses its input/output prefix and its description:
  they are taken back from the declaration.
- A user function keeps its full name ('P.Drives.f'), which the back end gives to its
  CasADi Function, and CasADi refuses dots: the function is named with underscores.
"""
from __future__ import annotations

import copy
import re
from collections.abc import Iterator

from pymoca import ast
from pymoca.tree import flatten as pm_flatten


def flatten(tree: ast.Tree, class_name: str) -> ast.Tree:
    """pymoca's flat tree of the class, repaired (what the CasADi back end then reads)."""
    flat = pm_flatten(tree, ast.ComponentRef.from_string(class_name))
    flat_cls = flat.classes[class_name]
    add_package_constants(tree, flat_cls)
    cls: ast.Class = tree
    for part in class_name.split("."):
        cls = cls.classes[part]
    restore_declarations(cls, flat_cls)
    name_functions(flat)
    return flat


def name_functions(flat: ast.Tree) -> None:
    """Each function class of the flat tree named as CasADi allows (letters, digits and
    single underscores); the tree still finds it under its full name."""
    for c in flat.classes.values():
        if c.type == "function":
            c.name = re.sub(r"_+", "_", re.sub(r"\W", "_", c.name)).strip("_")


def nodes(root: object) -> Iterator[object]:
    """Every node below root (lists included) once, not following types, scopes or
    parents, nor into classes."""
    stack = [root]
    seen: set[int] = set()
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        yield n
        if isinstance(n, list):
            stack.extend(n)
        elif isinstance(n, ast.Node) and not isinstance(n, ast.Class):
            stack.extend(v for k, v in vars(n).items() if k not in ("parent", "scope", "type"))


_ATTRIBUTES = ("value", "start", "min", "max", "nominal")


def _package_constant(tree: ast.Tree, ref: str) -> ast.Symbol | None:
    """The flat symbol of `ref` if it names a package's constant bound to a number
    ('P.Units.pi')."""
    path, _, name = ref.rpartition(".")
    node: ast.Class = tree
    for part in path.split(".") if path else ():
        node = node.classes.get(part)
        if node is None:
            return None
    sym = node.symbols.get(name) if node is not tree else None
    if sym is None or "constant" not in sym.prefixes or sym.class_modification is None:
        return None
    # the parsed declaration holds its binding as the 'value' modification
    value = next((a.value.modifications[0] for a in sym.class_modification.arguments
                  if isinstance(a.value, ast.ElementModification) and a.value.component.name == "value"
                  and a.value.modifications), None)
    if not (isinstance(value, ast.Primary) and isinstance(value.value, (int, float))):
        return None    # a constant bound to an expression is left to pymoca
    flat = copy.copy(sym)
    flat.name, flat.value, flat.class_modification = ref, value, None
    return flat


def add_package_constants(tree: ast.Tree, flat_cls: ast.Class) -> None:
    """pymoca leaves a package constant used in an expression ('2*Units.pi*f') as a
    reference to 'P.Units.pi', which its CasADi back end cannot find. The flat model gets
    it as a constant of its own (MLS 5.6: package constants are part of the flat model)."""
    roots = [flat_cls.equations, flat_cls.initial_equations,
             [[getattr(s, a, None) for a in _ATTRIBUTES] for s in flat_cls.symbols.values()]]
    refs = {str(n) for n in nodes(roots) if isinstance(n, ast.ComponentRef)}
    for ref in sorted(refs - set(flat_cls.symbols)):
        sym = _package_constant(tree, ref)
        if sym is not None:
            flat_cls.symbols[ref] = sym



# -- declarations of short-class types -------------------------------------------------

_BUILTIN = ("Real", "Integer", "Boolean", "String")


def _find(scope: ast.Class | None, ref: str) -> ast.Class | None:
    """The class `ref` names seen from `scope` (its own classes, then the enclosing ones',
    then its imports); None if not found."""
    parts = ref.split(".")
    while scope is not None:
        node: ast.Class | None = scope
        for part in parts:
            node = node.classes.get(part) if node is not None else None
        if node is not None:
            return node
        imported = _imported(scope, parts)
        if imported is not None:
            return imported
        scope = scope.parent
    return None


def _imported(scope: ast.Class, parts: list[str]) -> ast.Class | None:
    for key, imp in scope.imports.items():
        if not isinstance(imp, ast.ImportClause):
            continue
        for comp in imp.components:
            path = str(comp).split(".")
            if imp.unqualified:                          # import A.B.*
                target = _find(_root(scope), ".".join(path + parts))
            elif key == parts[0]:                        # import A.B.C, import C = A.B.C
                target = _find(_root(scope), ".".join(path + parts[1:]))
            else:
                continue
            if target is not None:
                return target
    return None


def _root(c: ast.Class) -> ast.Class:
    while c.parent is not None:
        c = c.parent
    return c


def _is_short_type(c: ast.Class | None) -> bool:
    """A 'type T = Real(...)' (its extends chain ends in a built-in type)."""
    while c is not None and c.type == "type":
        if c.name in _BUILTIN:
            return True
        base = c.extends[0].component if c.extends else None
        if base is None:
            return False
        if str(base) in _BUILTIN:
            return True
        c = _find(c.parent, str(base))
    return False


def _declarations(cls: ast.Class, prefix: str, out: dict[str, ast.Symbol]) -> None:
    """flat name -> declaration of every component of cls, its base classes' and (with
    their prefix) its components' own."""
    for ext in cls.extends:
        base = _find(cls.parent, str(ext.component)) if ext.component is not None else None
        if base is not None:
            _declarations(base, prefix, out)
    for name, sym in cls.symbols.items():
        out[prefix + name] = sym
        typ = _find(cls, str(sym.type)) if isinstance(sym.type, ast.ComponentRef) else None
        if typ is not None and typ.type != "type":
            _declarations(typ, f"{prefix}{name}.", out)


def restore_declarations(cls: ast.Class, flat_cls: ast.Class) -> None:
    """Give the flat symbols of short-class-typed components their description, and the
    top-level ones their input/output prefix, from their declarations."""
    decls: dict[str, ast.Symbol] = {}
    _declarations(cls, "", decls)
    for name, decl in decls.items():
        flat = flat_cls.symbols.get(name)
        if flat is None or not isinstance(decl.type, ast.ComponentRef) \
                or not _is_short_type(_find(decl.parent if isinstance(decl.parent, ast.Class) else cls,
                                            str(decl.type))):
            continue
        if not flat.comment and decl.comment:
            flat.comment = decl.comment
        if "." not in name:
            flat.prefixes += [p for p in ("input", "output") if p in decl.prefixes and p not in flat.prefixes]
