"""Train robomimic's BC on 04's --export, briefly, to show a foreign learner takes the curated file (issue #35).

Runs in the robosuite venv once robomimic's trainer can import: it needs torchvision, matplotlib and tensorboard,
which make_robosuite's venv lacks (on this machine: pip install torch==2.14.1 torchvision==0.29.1 matplotlib
tensorboard, about 5.5 GB). Rollouts are off (they would need robomimic's robosuite wrapper, written for older
robosuite); 3 epochs of 100 steps only show that robomimic trains and validates on the file's train/valid keys.

  python train_robomimic.py CURATED.hdf5 OUTPUT_DIR
"""
import sys

import torch
from robomimic.config import config_factory
from robomimic.scripts.train import train

config = config_factory("bc")
with config.values_unlocked():
    config.train.data = sys.argv[1]
    config.train.output_dir = sys.argv[2]
    config.train.hdf5_filter_key = "train"
    config.train.hdf5_validation_filter_key = "valid"
    config.train.num_epochs = 3
    config.experiment.epoch_every_n_steps = 100
    config.experiment.validation_epoch_every_n_steps = 10
    config.experiment.validate = True
    config.experiment.rollout.enabled = False
    config.experiment.save.enabled = True
    config.experiment.logging.log_tb = False
    config.experiment.name = "bc_curated"
    config.observation.modalities.obs.low_dim = ["robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object-state"]
    config.train.cuda = False
train(config, device=torch.device("cpu"))
print(f"robomimic BC: {config.train.num_epochs} epochs of {config.experiment.epoch_every_n_steps} steps on {sys.argv[1]}, "
      f"checkpoints under {sys.argv[2]}")
