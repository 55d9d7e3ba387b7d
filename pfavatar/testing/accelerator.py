"""A stand-in accelerator: the GPU path of the product, tested on a CPU-only machine.

PyTorch's PrivateUse1 backend is renamed `standin` and registered as a Python backend; a
tensor on it is a wrapper subclass holding a real CPU tensor, and a dispatch mode runs every
op on the wrapped CPU tensors under CUDA's device rules:

- an op mixing a stand-in tensor with a CPU tensor that is not a 0-dim scalar raises, as on
  CUDA (indices of `index`/`index_put` may be CPU tensors, and copies may cross devices);
- a factory with a CPU generator and a stand-in device raises (CUDA needs a CUDA generator);
- `.numpy()` of a stand-in tensor raises (like a CUDA tensor's).

It counts host syncs, the ops that make the host wait for the device: reading a value
(`.item()`, `float()`, `bool()` of a tensor), copies to the CPU (`.cpu()`, `.tolist()`) and ops
whose output size depends on the data (`nonzero`, boolean-mask indexing, `masked_select`,
`unique`, ...). Numerics are the CPU's own, so a run on the stand-in must give the same
numbers as an all-CPU run.

    with StandinAccelerator() as acc:
        net = torch.nn.Linear(4, 2).to(acc.device)
        ...
        acc.syncs  # Counter: op name -> host syncs
"""

from __future__ import annotations

from collections import Counter

import torch
from torch.overrides import TorchFunctionMode
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_flatten, tree_map

NAME = "standin"
_ACTIVE: list["StandinAccelerator"] = []
aten = torch.ops.aten

# ops whose output size depends on the values: the host waits for the device to size the result
DATA_DEPENDENT = {aten.nonzero.default, aten.masked_select.default, aten._unique2.default, aten.unique_dim.default,
                  aten.unique_consecutive.default, aten.bincount.default, aten.repeat_interleave.Tensor,
                  aten.equal.default, aten._local_scalar_dense.default}
COPIES = {aten._to_copy.default, aten.copy_.default, aten._copy_from.default, aten._copy_from_and_resize.default}
INDEXING = {aten.index.Tensor, aten.index_put.default, aten.index_put_.default, aten._index_put_impl_.default}


def register() -> torch.device:
    """Rename PrivateUse1 to `standin` and register it as a Python backend (once per process)."""
    current = torch._C._get_privateuse1_backend_name()
    if current != NAME:
        if current != "privateuseone":
            raise RuntimeError(f"the PrivateUse1 backend is already registered as {current!r}")
        from torch.utils.backend_registration import _DummyBackendModule, _setup_privateuseone_for_python_backend

        class Module(_DummyBackendModule):  # torch.standin: what torch asks of a device module
            def get_amp_supported_dtype(self):  # autocast contexts (gradient checkpointing opens one per device)
                return [torch.bfloat16, torch.float16]

        _setup_privateuseone_for_python_backend(NAME, backend_module=Module())
    return torch.device(NAME, 0)


class StandinTensor(torch.Tensor):
    """A tensor on the stand-in device; `elem` is the CPU tensor that holds its values."""

    elem: torch.Tensor

    @staticmethod
    def __new__(cls, elem: torch.Tensor):
        return torch.Tensor._make_wrapper_subclass(
            cls, elem.shape, strides=elem.stride(), storage_offset=elem.storage_offset(), dtype=elem.dtype,
            layout=elem.layout, device=torch.device(NAME, 0), requires_grad=elem.requires_grad)

    def __init__(self, elem: torch.Tensor):
        self.elem = elem

    def __repr__(self) -> str:
        return f"StandinTensor({self.elem!r})"

    @classmethod
    def __torch_function__(cls, func, types, args=(), kwargs=None):
        if func in (torch.Tensor.tolist, torch.Tensor.__format__):  # a copy to the CPU, as on CUDA
            return getattr(args[0].cpu(), func.__name__)(*args[1:])
        if func in (torch.Tensor.numpy, torch.Tensor.__array__):
            raise TypeError(f"can't convert {NAME}:0 device type tensor to numpy. Use Tensor.cpu() to copy the tensor to host memory first.")
        with torch._C.DisableTorchFunctionSubclass():
            return func(*args, **(kwargs or {}))

    @classmethod
    def __torch_dispatch__(cls, func, types, args=(), kwargs=None):
        if not _ACTIVE:
            raise RuntimeError(f"{func}: a stand-in tensor used outside its StandinAccelerator context")
        return _ACTIVE[-1].run(func, args, kwargs or {})


class _Constructors(TorchFunctionMode):
    """`torch.tensor(data, device=standin)` and kin build on the CPU below the dispatcher: build
    there, then copy to the stand-in device, as CUDA's constructors do."""

    BUILDERS = (torch.tensor, torch.as_tensor, torch.asarray)

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = dict(kwargs or {})
        if func in self.BUILDERS and kwargs.get("device") is not None and _is_standin_device(kwargs["device"]):
            device = kwargs.pop("device")
            return func(*args, **kwargs).to(device)
        return func(*args, **kwargs)


def _involves_standin(args, kwargs) -> bool:
    """A cheap scan (tensors at the top level or in a list, the device keyword) for the mode's fast path."""
    for a in (*args, *kwargs.values()):
        if isinstance(a, StandinTensor) or (isinstance(a, (list, tuple)) and any(isinstance(x, StandinTensor) for x in a)):
            return True
    return kwargs.get("device") is not None and _is_standin_device(kwargs["device"])


def _is_standin_device(x) -> bool:
    return isinstance(x, (torch.device, str)) and torch.device(x).type == NAME


class StandinAccelerator(TorchDispatchMode):
    """The dispatch mode of the stand-in device (see the module doc); `syncs` counts host syncs."""

    def __init__(self):
        super().__init__()
        self.device = register()
        self.syncs: Counter = Counter()

    @property
    def total_syncs(self) -> int:
        return sum(self.syncs.values())

    def __enter__(self):
        _ACTIVE.append(self)
        self._constructors = _Constructors()
        self._constructors.__enter__()
        return super().__enter__()

    def __exit__(self, *exc):
        _ACTIVE.remove(self)
        super().__exit__(*exc)
        return self._constructors.__exit__(*exc)

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if not _involves_standin(args, kwargs):  # plain CPU work: run as is (the mode sees every op)
            return func(*args, **kwargs)
        return self.run(func, args, kwargs)

    # ---- one op ----
    def run(self, func, args, kwargs):
        kwargs = dict(kwargs)
        to_device = kwargs.get("device")
        target_standin = _is_standin_device(to_device) if to_device is not None else None
        flat, _ = tree_flatten((args, kwargs))
        on_device = [t for t in flat if isinstance(t, StandinTensor)]
        if on_device or target_standin:
            self._check(func, args, kwargs, on_device, target_standin)
        if target_standin:
            kwargs["device"] = torch.device("cpu")
        elems = {}

        def unwrap(x):
            if isinstance(x, StandinTensor):
                elems[id(x.elem)] = x
                return x.elem
            return x

        out = func(*tree_map(unwrap, args), **tree_map(unwrap, kwargs))
        if func in COPIES:  # the destination decides where the result lives
            if func is aten._to_copy.default:
                wrap = target_standin if target_standin is not None else bool(on_device)
            else:
                wrap = isinstance(args[0], StandinTensor) or (func is not aten.copy_.default and target_standin)
        else:
            wrap = bool(on_device) or bool(target_standin)

        def rewrap(x):
            if isinstance(x, torch.Tensor):
                if id(x) in elems:  # in-place or out= op: return the caller's own tensor
                    return elems[id(x)]
                return StandinTensor(x) if wrap else x
            return x

        return tree_map(rewrap, out)

    def _check(self, func, args, kwargs, on_device, target_standin) -> None:
        name = str(func.overloadpacket.__name__)
        gen = kwargs.get("generator")
        if target_standin and gen is not None and gen.device.type == "cpu" and func not in COPIES:
            raise RuntimeError(f"{func}: Expected a '{NAME}' device type for generator but found 'cpu'")
        if func in COPIES:
            to_cpu = (func is aten._to_copy.default and kwargs.get("device") is not None and not target_standin) or (
                func is not aten._to_copy.default and not isinstance(args[0], StandinTensor))
            if to_cpu and on_device:
                self.syncs[f"{name} to cpu"] += 1
            return
        mixed_args = args
        if name.endswith("_like") and target_standin:  # the input only gives the shape: empty_like(cpu, device=...)
            mixed_args = args[1:]
        if func in INDEXING:
            indices = args[1] if len(args) > 1 else kwargs.get("indices", ())
            if any(isinstance(i, StandinTensor) and i.dtype == torch.bool for i in indices or ()):
                self.syncs[f"{name} with a boolean mask"] += 1
            mixed_args = (args[0], *args[2:])  # CPU index tensors are allowed, as on CUDA
        cpu = [t for t in tree_flatten((mixed_args, kwargs))[0]
               if isinstance(t, torch.Tensor) and not isinstance(t, StandinTensor) and t.dim() > 0]
        if cpu and (on_device or target_standin):
            raise RuntimeError(f"{func}: Expected all tensors to be on the same device, but found at least two devices, "
                               f"{NAME}:0 and cpu! (a CPU tensor of shape {tuple(cpu[0].shape)})")
        if func in DATA_DEPENDENT and on_device:
            self.syncs[name] += 1
