"""Flying plans: aircraft models that follow an exported or planned mission and report how the
flight departs from the plan. ``torchiso.uav.flight.jsbsim`` flies a mission in the JSBSim flight
dynamics model (``pip install "torchiso[sim]"``)."""
