# DDPG actor-critic (paper Methods 5.1, Table 1); mmtorchrl/agents/networks.py, factories.py.
loss: ddpg             # ddpg (torchrl DDPGLoss) | td3 (torchrl TD3Loss: twin critics, target smoothing, delayed actor)
loss_function: l2      # critic regression loss: l2 | smooth_l1 | l1
encoder: auto          # auto: mlp in free space (the sensor is all zeros there), cnn (paper conv net) elsewhere;
                       # cnn_small: two strided convs (16, 32 filters, no BatchNorm) -> MLP (mlp_hidden);
                       # mlp_sensor: MLP (mlp_hidden) on target + flattened sensor, much cheaper than cnn on a CPU
mlp_hidden: [256, 256] # mlp / mlp_sensor encoders: hidden layer widths of actor and critic
target_units: 32       # cnn encoder: target (critic: target + action) -> FC of this width (paper: 32)
merge_units: 64        # cnn encoder: merged conv + target features -> FC of this width (paper: 64)
channels_last: true    # cnn encoder: channels_last memory layout (about 2x faster conv on CPU)
memory: none           # none: feed-forward networks; gru: a GRU in actor and critic (recurrent TD3 on replayed
                       # windows, replay.seq_len / burn_in; encoders cnn_small, mlp, mlp_sensor; agent=td3 only)
memory_units: 128      # memory=gru: size of the GRU's state
gamma: 0.99            # discount factor (Table 1)
tau: 0.01              # soft target update weight: the paper's beta (torchrl SoftUpdate tau; its eps = 1 - tau)
lr_actor: 1.0e-3       # Adam learning rate of the actor (Table 1: 2.5e-4, see agent=ddpg_paper)
lr_critic: 1.0e-3      # Adam learning rate of the critic (Table 1: 2.5e-4)
preact_l2: 0.0         # weight of the actor's mean squared pre-activation (tanh/sigmoid input) in its loss; 0 = off
                       # (free space: 0 lets v' saturate at full speed, transport 0.91 vs 0.86 v_max with 1e-3, docs/TRAINING.md)
batch_size: 256        # minibatch size B (Table 1: 64; fewer, larger updates learn faster per CPU second)
init_policy: null      # a shipped policy, a policy/checkpoint file or a run dir: the actor starts from its weights
                       # (fine-tuning; the same network needed), the critic and optimisers afresh; null = from scratch
critic_warmup: 0       # the first this many gradient updates train the critic only (the actor stays as it is): a
                       # fine-tuned actor (init_policy) is not dragged by a critic that starts afresh
noise:                 # Ornstein-Uhlenbeck exploration noise, one process per env and action dimension
  sigma: 0.5           # volatility (Table 1)
  theta: 0.15          # mean reversion speed (Table 1)
  dt: 0.1              # OU time step per control step (= t_c in tau); stationary std sigma/sqrt(2 theta) = 0.91
  eps_init: 1.0        # initial noise scale (multiplies the OU sample)
  eps_end: 0.1         # final noise scale
  anneal_frames: 50000 # frames over which the scale falls linearly to eps_end; null = collector.total_frames
td3:                   # only used with loss=td3
  policy_noise: 0.2    # std of the target policy smoothing noise
  noise_clip: 0.5      # clip of the target policy smoothing noise
  actor_delay: 2       # actor and target networks are updated every this many critic updates
