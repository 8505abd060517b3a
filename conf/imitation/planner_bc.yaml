# imitation=planner, with behaviour cloning drawing a full batch from its own buffer of 500k labelled real
# transitions (not the ~1 in 5 of the replay batch) and 12k pure behaviour-cloning steps once the demonstrations
# are in (then an evaluation: best.pt may be that actor). Used by the channel recipes of conf/experiment/_planner_bc.yaml.
defaults:
  - planner
  - _self_
bc_capacity: 500000
pretrain_updates: 12000
