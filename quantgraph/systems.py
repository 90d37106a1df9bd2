"""Discrete-time dynamics ``x_{k+1} = f(x_k, u_k)`` and rollouts.

* ``LinearSystem``: ``x_{k+1} = A x_k + B u_k``; ``from_continuous`` is the
  exact zero-order hold ``[[A, B], [0, I]] = expm([[A_c, B_c], [0, 0]]·dt)``.
* ``double_integrator(dt)``: ``A = [[1, dt], [0, 1]]``, ``B = [dt²/2, dt]``.
* ``CartPole``: state ``(q, θ, q̇, θ̇)``, ``θ = 0`` upright, force ``u`` on the
  cart (Barto–Sutton–Anderson / Florian equations, ``l`` the pole's half
  length)::

      θ̈ = (g sin θ − cos θ · (u + m l θ̇² sin θ)/(m + M)) / (l (4/3 − m cos²θ/(m + M)))
      q̈ = (u + m l (θ̇² sin θ − θ̈ cos θ)) / (m + M)

  integrated as in the authors' script: ``v ← v + a·dt``,
  ``p ← p + v_old·dt + a·dt²``.

Every system has ``n_states``, ``n_inputs``, ``is_linear`` and a pure
``step(x, u)``; systems are pytrees, so ``jax.grad`` reaches their parameters.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jax.scipy.linalg

from ._checks import as_float_array, check_shape, is_concrete, pytree_dataclass, set_field


@pytree_dataclass
class LinearSystem:
    """``x_{k+1} = A x + B u``. ``A``: ``(n_x, n_x)``; ``B``: ``(n_x, n_u)`` (or ``(n_x,)``)."""

    A: jax.Array
    B: jax.Array

    def __post_init__(self):
        A = as_float_array("A", self.A, ndim=2)
        if A.shape[0] != A.shape[1] or A.shape[0] == 0:
            raise ValueError(f"A must be square and non-empty, got shape {tuple(A.shape)}")
        B = as_float_array("B", self.B, ndim=(1, 2))
        if B.ndim == 1:
            B = B[:, None]
        if B.shape[0] != A.shape[0] or B.shape[1] == 0:
            raise ValueError(f"B must have shape ({A.shape[0]}, n_u) with n_u >= 1 to match "
                             f"A of shape {tuple(A.shape)}, got {tuple(B.shape)}")
        set_field(self, "A", A)
        set_field(self, "B", B)

    is_linear = True

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    def step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        return self.A @ x + self.B @ u

    @classmethod
    def from_continuous(cls, Ac, Bc, dt) -> "LinearSystem":
        """Exact zero-order-hold discretisation of ``ẋ = A_c x + B_c u`` with step ``dt``."""
        Ac = as_float_array("Ac", Ac, ndim=2)
        Bc = as_float_array("Bc", Bc, ndim=(1, 2))
        if Bc.ndim == 1:
            Bc = Bc[:, None]
        n, m = Ac.shape[0], Bc.shape[1]
        check_shape("Ac", Ac, ((n, n),))
        check_shape("Bc", Bc, ((n, m),))
        dt = _positive("dt", dt)
        block = jnp.zeros((n + m, n + m)).at[:n, :n].set(Ac).at[:n, n:].set(Bc)
        phi = jax.scipy.linalg.expm(block * dt)
        return cls(phi[:n, :n], phi[:n, n:])


def double_integrator(dt: float = 0.1) -> LinearSystem:
    """Position/velocity under a force: the paper's double integrator (exact ZOH)."""
    dt = _positive("dt", dt)
    return LinearSystem(jnp.array([[1.0, dt], [0.0, 1.0]]), jnp.array([[dt**2 / 2], [dt]]))


@pytree_dataclass
class CartPole:
    """Nonlinear cart pole; parameters are pytree leaves (differentiable)."""

    dt: jax.Array
    pole_mass: jax.Array
    cart_mass: jax.Array
    half_length: jax.Array
    gravity: jax.Array

    def __post_init__(self):
        for name in ("dt", "pole_mass", "cart_mass", "half_length", "gravity"):
            set_field(self, name, _positive(name, getattr(self, name)))

    is_linear = False
    n_states = 4
    n_inputs = 1

    def accelerations(self, x: jax.Array, force: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``(q̈, θ̈)`` at state ``x`` under the cart force."""
        m, M, l, g = self.pole_mass, self.cart_mass, self.half_length, self.gravity
        theta, theta_dot = x[1], x[3]
        sin, cos = jnp.sin(theta), jnp.cos(theta)
        total = m + M
        push = (force + m * l * theta_dot**2 * sin) / total
        theta_acc = (g * sin - cos * push) / (l * (4.0 / 3.0 - m * cos**2 / total))
        cart_acc = push - m * l * theta_acc * cos / total
        return cart_acc, theta_acc

    def step(self, x: jax.Array, u: jax.Array) -> jax.Array:
        dt = self.dt
        cart_acc, theta_acc = self.accelerations(x, u[0])
        acc = jnp.stack([cart_acc, theta_acc])
        pos, vel = x[:2], x[2:]
        return jnp.concatenate([pos + vel * dt + acc * dt**2, vel + acc * dt])


def cart_pole(dt: float = 0.05, pole_mass: float = 0.1, cart_mass: float = 1.0,
              half_length: float = 0.5, gravity: float = 9.81) -> CartPole:
    """The paper's cart pole (DESIGN.md §3): ``m = 0.1``, ``M = 1``, ``l = 0.5``, ``g = 9.81``."""
    return CartPole(dt, pole_mass, cart_mass, half_length, gravity)


def rollout(system, x0: jax.Array, us: jax.Array) -> jax.Array:
    """States ``x_0 … x_T`` under controls ``us`` of shape ``(T, n_u)``; returns ``(T+1, n_x)``."""
    x0 = as_float_array("x0", x0, ndim=1)
    us = as_float_array("us", us, ndim=(1, 2))
    if us.ndim == 1:
        us = us[:, None]
    check_shape("x0", x0, ((system.n_states,),))
    if us.shape[1] != system.n_inputs:
        raise ValueError(f"us must have shape (T, {system.n_inputs}), got {tuple(us.shape)}")

    def advance(x, u):
        nxt = system.step(x, u)
        return nxt, nxt

    _, xs = jax.lax.scan(advance, x0, us)
    return jnp.concatenate([x0[None], xs])


def _positive(name: str, value) -> jax.Array:
    arr = as_float_array(name, value, ndim=0)
    if is_concrete(arr) and not float(arr) > 0:
        raise ValueError(f"{name} must be > 0, got {float(arr)}")
    return arr
