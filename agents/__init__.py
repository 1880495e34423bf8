"""The SAC agent for the passive biped (torch); it uses the suite through dm_env only."""

from agents import triton_isolation

triton_isolation.load_triton()  # before torch imports it; see the module's docstring
