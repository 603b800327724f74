"""Flying plans: a batched point-mass flight simulation of the fleet under wind and gusts
(:mod:`.simulate`, with :mod:`.pointmass`, :mod:`.guidance` and :mod:`.wind`; ``docs/MODEL.md``,
"Flight simulation"), and the JSBSim flight dynamics model flying an exported mission
(:mod:`.jsbsim`, ``pip install "torchiso[sim]"``; "Flying a mission in JSBSim")."""
