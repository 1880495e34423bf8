"""The learner's parameters in one flat tensor, and Adam on it with torch's fused kernel.

At the paper's network sizes, per-tensor optimiser bookkeeping costs more than the arithmetic;
one flat tensor for every parameter (and one for the gradients) makes Adam and the Polyak
average a few calls each, and lets another process share them (`agents.learner.actor_worker`).
"""

import numbers

import torch


class FlatParameters:
  """Re-homes the parameters of `modules` into one flat tensor, with a flat gradient beside it.

  Each parameter becomes a view of `data`; `grads` are the matching views of `grad`.
  """

  def __init__(self, *modules):
    self._params = [p for m in modules for p in m.parameters()]
    data = torch.cat([p.detach().reshape(-1) for p in self._params])
    self.adopt(data, torch.zeros_like(data))

  def adopt(self, data, grad):
    """Makes the parameters views of `data` (taking its values) and the gradients views of
    `grad`: flat tensors of the same size, e.g. another process's, in shared memory."""
    if data.shape != grad.shape or len(data) != sum(p.numel() for p in self._params):
      raise ValueError(f'{len(data)} values for {sum(p.numel() for p in self._params)} parameters')
    self.data, self.grad, self.grads = data, grad, []
    offset = 0
    for p in self._params:
      n = p.numel()
      p.data = data[offset:offset + n].view_as(p)
      self.grads.append(grad[offset:offset + n].view_as(p))
      offset += n


class Adam:
  """Adam (Kingma & Ba, 2015) on one flat tensor, with torch's fused CPU kernel (the arithmetic
  of torch.optim.Adam(fused=True)); consecutive sections may have their own learning rates."""

  def __init__(self, params, lr, betas=(0.9, 0.999), eps=1e-8):
    """Args: `params`, a flat tensor updated in place; `lr`, a float, or a list of
    (size, learning rate) for consecutive sections that cover `params`."""
    sections = [(params.numel(), lr)] if isinstance(lr, numbers.Real) else lr
    if sum(size for size, _ in sections) != params.numel():
      raise ValueError(f'learning-rate sections {sections} do not cover {params.numel()} values')
    self.params, self.betas, self.eps = params, betas, eps
    self.exp_avg = torch.zeros_like(params)
    self.exp_avg_sq = torch.zeros_like(params)
    self._step = torch.zeros(())  # the kernel reads the step count from a tensor
    self._groups = {}  # learning rate -> slices of the flat tensors: one kernel call each
    start = 0
    for size, rate in sections:
      self._groups.setdefault(float(rate), []).append(slice(start, start + size))
      start += size

  @property
  def steps(self):
    """Steps taken (exact to 2^24, as in torch.optim.Adam's float32 step count)."""
    return int(self._step)

  def step(self, grad):
    beta1, beta2 = self.betas
    self._step += 1
    for lr, slices in self._groups.items():
      torch._fused_adam_(  # pylint: disable=protected-access
          [self.params[s] for s in slices], [grad[s] for s in slices],
          [self.exp_avg[s] for s in slices], [self.exp_avg_sq[s] for s in slices], [],
          [self._step] * len(slices), lr=lr, beta1=beta1, beta2=beta2, weight_decay=0.0,
          eps=self.eps, amsgrad=False, maximize=False)

  def state_dict(self):
    return {'exp_avg': self.exp_avg.clone(), 'exp_avg_sq': self.exp_avg_sq.clone(),
            'steps': self.steps}

  def load_state_dict(self, state):
    self.exp_avg.copy_(state['exp_avg'])
    self.exp_avg_sq.copy_(state['exp_avg_sq'])
    self._step.fill_(int(state['steps']))
