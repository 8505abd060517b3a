"""Shipped policy files (<name>.pt); see mmtorchrl.list_pretrained() and mmtorchrl.load_policy(name)."""
