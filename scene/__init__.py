"""Road scenarios (SUMO or highway-env) with the ego, the traffic and their vehicle meshes."""
