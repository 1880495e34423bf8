"""The SAC agent for the passive biped (torch). It steps the suite through `suite.load` and
dm_env's TimeStep, and reads only the suite's public names (observation layout, mirror maps,
actuator scale, default starts)."""

from agents import triton_isolation

triton_isolation.load_triton()  # before torch imports it; see the module's docstring
