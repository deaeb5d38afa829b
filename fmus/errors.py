"""Errors of the Modelica -> FMU compiler.

Every failure a user can cause (bad Modelica, an unsupported construct, a model the
explicit-ODE back end cannot solve) is a CompileError whose message names the file and
line or the class and construct, and says what to do about it.
"""


class CompileError(Exception):
    """A Modelica source or class that this compiler cannot turn into an FMU."""


class ModelicaSyntaxError(CompileError):
    """Syntax error in a .mo file; the message starts with 'file:line:column:'."""


class UnsupportedConstruct(CompileError):
    """A Modelica construct the pymoca/CasADi pipeline does not support."""


class UnknownClass(CompileError):
    """The requested class does not exist in the loaded sources."""


class StructuralError(CompileError):
    """The flattened model is not an explicit ODE we can generate (loops, index > 1)."""


class ToolchainError(CompileError):
    """The C compiler or the packaging step failed."""


class CompilerWarning(UserWarning):
    """What gcc warned of (-Wall) while building an FMU: shown to the user, and an error
    in the tests (pyproject.toml's filterwarnings)."""
