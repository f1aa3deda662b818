"""Learned stiffness policies trained with stable-baselines3 (training and evaluation)."""
