"""Flying a plan: a batched point-mass flight simulation of the fleet under wind and gusts
(:mod:`.simulate`, with :mod:`.pointmass`, :mod:`.guidance` and :mod:`.wind`). ``docs/MODEL.md``,
"Flight simulation"."""
