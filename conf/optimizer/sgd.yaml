# SGD with momentum (its rate: task.lr, which SGD usually wants 10-100x Adam's).
name: sgd             # torch.optim.SGD
momentum: 0.9         # heavy-ball momentum
nesterov: false       # Nesterov momentum
weight_decay: 0.0     # L2 penalty
