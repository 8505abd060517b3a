# Slurm cluster: every sweep point becomes one job of a Slurm array (hydra-submitit-launcher,
# optional extra: pip install -c constraints.txt -e ".[slurm]").
#   python train.py -m hydra/launcher=slurm hydra.launcher.partition=<yours> \
#       motor=full_control,rotor,translator motor.R=1,3,5 env.lam=0,0.194,0.434,0.867 train.threads=4 \
#       train.logger.progress=false
# Extends the plugin's `submitit_slurm` schema (hydra_plugins.hydra_submitit_launcher.config.SlurmQueueConf);
# every field below maps to an sbatch option and can be overridden as hydra.launcher.<field>=...
defaults:
  - submitit_slurm
  - _self_

partition: null         # sbatch --partition; null = the cluster's default partition
account: null           # sbatch --account (charge the jobs to this account), if the cluster needs one
qos: null               # sbatch --qos, if the cluster needs one
timeout_min: 180        # sbatch --time per run, in minutes (a CPU run of the default 300k frames takes well under this)
cpus_per_task: 4        # sbatch --cpus-per-task; set train.threads to the same number
gpus_per_node: 0        # GPUs per run; with 1 also set env.device=cuda
mem_gb: 8               # memory per run in GB (the 500k-transition replay buffer is a few hundred MB)
nodes: 1                # one node per run (training is single-process)
tasks_per_node: 1       # one task per run
array_parallelism: 64   # at most this many runs of the sweep in the queue at once
max_num_timeout: 0      # resubmissions after a timeout; > 0 needs resume=<run dir>/checkpoints/last.pt logic
setup: null             # shell lines run before the job, e.g. ["source /path/to/.venv/bin/activate"]
additional_parameters: {}  # any other sbatch option, e.g. {mail-type: END}
submitit_folder: ${hydra.sweep.dir}/.submitit/%j  # submitit's pickles and the jobs' stdout/stderr
