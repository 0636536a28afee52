"""Native links between compiled functions: a C-ABI entry point per record type, called through
its address, so that code compiled once can call code compiled per type.

Why: numba passes a record (a ``NamedTuple`` of arrays) to a compiled callee as every word of
every array (7-11 each), a few hundred words for the engine's records; a loop that re-enters a
callee holding them once per step pays that every step.  The engine therefore runs its whole loop
in one function compiled once per composition of parts, and calls the per-controller law through
a C function pointer that takes raw data pointers (``linked_entry`` defines it inside the
per-controller caller, :func:`call_linked` calls it): a few words per call.

* :func:`view_of` -- a C-contiguous array view of a known shape at a data pointer (no owner);
* :func:`linked_entry` -- ``(address of the entry point for the record's type, address of a
  slot holding the record)``, the entry point built from ``impl(record, p_0, ..., p_{n-1})``
  (``p_k`` float64 pointers; returns the numba status code, 0 when ``impl`` returned);
* :func:`call_linked` -- calls such an entry point with the data pointers of ``n`` float64
  arrays, returns its status code.

Under ``NUMBA_DISABLE_JIT`` none of this exists: callers take their direct path then.
"""

from __future__ import annotations

import hashlib

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

__all__ = ["view_of", "linked_entry", "call_linked", "FLOAT_POINTER"]

FLOAT_POINTER = types.CPointer(types.float64)
_I8P = ir.IntType(8).as_pointer()
_I64 = ir.IntType(64)
_I32 = ir.IntType(32)


@intrinsic
def view_of(typingctx, ptr, shape):
    """A C-contiguous array of ``shape`` (a tuple of ints) over the memory at ``ptr`` (a typed
    pointer); the memory stays its owner's (no reference counting)."""
    if not isinstance(ptr, types.CPointer) or not isinstance(shape, types.BaseTuple):
        return None
    nd = len(shape)
    array_type = types.Array(ptr.dtype, nd, "C")
    sig = array_type(ptr, shape)

    def codegen(context, builder, signature, args):
        array = context.make_array(array_type)(context, builder)
        dims = [context.cast(builder, d, t, types.intp)
                for d, t in zip(cgutils.unpack_tuple(builder, args[1], nd), signature.args[1])]
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(ptr.dtype)))
        strides, step = [], itemsize
        for d in reversed(dims):
            strides.insert(0, step)
            step = builder.mul(step, d)
        populate_array(array, data=args[0], shape=dims, strides=strides, itemsize=itemsize, meminfo=None)
        return array._getvalue()

    return sig, codegen


def _entry_type(n: int) -> ir.FunctionType:
    return ir.FunctionType(_I32, [_I8P] + [ir.DoubleType().as_pointer()] * n)


def linked_entry(impl, n: int, tag: str):
    """An intrinsic ``entry(record) -> (function address, record slot address)`` for
    ``impl(record, p_0, ..., p_{n-1})``: the C-ABI function ``int32 f(void *record, double *p_0,
    ...)`` is defined (internal linkage) in the calling function's module for the record's type,
    and the record is stored in a stack slot of the caller -- both valid while the caller runs.
    ``tag`` names the entry points (one per record type and tag)."""
    entry_type = _entry_type(n)

    @intrinsic
    def entry(typingctx, record):
        sig = types.UniTuple(types.int64, 2)(record)

        def codegen(context, builder, signature, args):
            module = builder.module
            name = f"homatt_{tag}_" + hashlib.sha1(str(record).encode()).hexdigest()[:20]
            fn = cgutils.get_or_insert_function(module, entry_type, name)
            if fn.is_declaration:
                fn.linkage = "internal"
                body = ir.IRBuilder(fn.append_basic_block("entry"))
                value = body.load(body.bitcast(fn.args[0], context.get_value_type(record).as_pointer()))
                impl_sig = types.none(record, *([FLOAT_POINTER] * n))
                cres = context.compile_subroutine(body, impl, impl_sig)
                status, _ = context.call_internal_no_propagate(body, cres.fndesc, impl_sig, [value, *fn.args[1:]])
                body.ret(body.trunc(status.code, _I32) if status.code.type != _I32 else status.code)
            slot = cgutils.alloca_once_value(builder, args[0])
            return context.make_tuple(builder, signature.return_type,
                                      [builder.ptrtoint(fn, _I64), builder.ptrtoint(slot, _I64)])

        return sig, codegen

    return entry


@intrinsic
def call_linked(typingctx, link, arrays):
    """Call the entry point ``link = (function address, record slot address)`` of
    :func:`linked_entry` with the data pointers of ``arrays`` (a tuple of float64 arrays, each
    contiguous); returns its status code (0: the law returned)."""
    if not isinstance(arrays, types.BaseTuple) or not all(
            isinstance(a, types.Array) and a.dtype == types.float64 for a in arrays):
        return None
    n = len(arrays)
    sig = types.int32(link, arrays)

    def codegen(context, builder, signature, args):
        fn_address, slot = cgutils.unpack_tuple(builder, args[0], 2)
        fn = builder.inttoptr(fn_address, _entry_type(n).as_pointer())
        pointers = [context.make_array(t)(context, builder, a).data
                    for t, a in zip(signature.args[1], cgutils.unpack_tuple(builder, args[1], n))]
        return builder.call(fn, [builder.inttoptr(slot, _I8P), *pointers])

    return sig, codegen
