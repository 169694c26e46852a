"""End-to-end reproduction: a job graph (city -> teacher -> transfer -> evaluation) run on a
local process pool or on Ray."""
