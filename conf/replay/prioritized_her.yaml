# Prioritized replay with hindsight relabelling at insertion time; mmtorchrl/agents/hindsight.py.
capacity: 500000       # replay memory size N_M (Table 1), in stored transitions (relabelled copies included)
prioritized: true      # true: TensorDictPrioritizedReplayBuffer (priorities = TD errors); false: uniform
alpha: 0.6             # priority exponent (0 = uniform)
beta: 0.4              # importance-sampling exponent (DDPGLoss weights the loss with it)
eps: 1.0e-6            # added to priorities so no transition gets probability 0
her_strategy: future   # future: a position reached later in the same episode; final: the episode's last position
her_ratio: 0.8         # fraction of stored transitions that are relabelled (0.8 = 4 copies per real one; 0 = no HER)
seq_len: 16            # agent.memory=gru: steps learned on per replayed window (agent.batch_size counts them)
burn_in: 16            # agent.memory=gru: steps before them that only warm the GRU's state up (from zero)
max_carry: 1000        # longest unfinished episode held back for relabelling (only matters without truncation)
