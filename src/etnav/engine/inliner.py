"""Numba's inlining of ``inline="always"`` functions, without its quadratic IR copy.

The engines inline their per-tick rules at the Numba IR level (``inline="always"``),
which keeps a tick's values in registers. Numba's inliner copies each callee's IR block
by block, each with a fresh ``deepcopy`` memo, so every block drags along its own copy of
the callee's whole scope (every variable of the callee), and it copies the callee twice
(once to splice in, once to hand back, a copy that its pass drops). The cost grows with
blocks x variables: on a cold start it was ~1 s of the single-robot engine's compile and
~1.5 s of the fleet's (``benchmarks/cold_compile.py``, ``docs/performance.md``).

:class:`Compiler` is Numba's own nopython pipeline with its inlining pass replaced by
:class:`InlineInlinables`, whose worker copies a callee once, with one memo, so that its
blocks share one scope as the original's do. The IR it splices in is the same as Numba's;
so is the machine code (``tests/test_inliner.py`` compares the assembly of the engines
compiled both ways). It is used only with the Numba versions it was checked against
(:data:`SUPPORTED`); with any other the engines compile with Numba's default pipeline.

The splicing in :meth:`InlineWorker.inline_ir` follows
``numba.core.inline_closurecall.InlineWorker.inline_ir`` of Numba 0.59-0.68
(BSD-2-Clause, Copyright (c) 2012, Anaconda, Inc.), with only the copy changed.
"""

from __future__ import annotations

import copy
from typing import Any

import numba
from numba.core import inline_closurecall as icc
from numba.core import ir, ir_utils, postproc
from numba.core.analysis import compute_cfg_from_blocks
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import PassManager, register_pass
from numba.core.ir_utils import (
    add_offset_to_labels,
    find_topo_order,
    guard,
    next_label,
    replace_vars,
    simplify_CFG,
)
from numba.core.untyped_passes import InlineInlinables as _NumbaInlineInlinables

__all__ = ["SUPPORTED", "Compiler", "InlineInlinables", "InlineWorker", "pipeline_class"]

#: ``(major, minor)`` of the Numba versions whose ``inline_ir`` this module follows.
SUPPORTED = ((0, 59), (0, 68))


def _version() -> tuple[int, int]:
    major, minor = numba.__version__.split(".")[:2]
    return int(major), int(minor)


def _copy_ir(the_ir: ir.FunctionIR) -> ir.FunctionIR:
    """A deep copy of ``the_ir``'s blocks with one memo: its blocks share one copy of
    the scope (Numba's per-block memo copies the scope once per block)."""
    out = the_ir.copy()
    memo: dict[int, Any] = {}
    out.blocks = {label: copy.deepcopy(block, memo) for label, block in the_ir.blocks.items()}
    return out


class InlineWorker(icc.InlineWorker):
    """Numba's inline worker, copying a callee once and running the callee's own untyped
    pipeline with this module's inlining pass (so nested inlines take it too)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._compiler_pipeline = untyped_pipeline

    def inline_ir(self, caller_ir, block, i, callee_ir, callee_freevars,  # type: ignore[no-untyped-def]
                  arg_typs=None):
        """Splice ``callee_ir`` in at statement ``i`` of ``block`` (Numba's steps, one
        copy). Returns ``(callee_ir, callee_blocks, var_dict, new_blocks)`` as Numba's
        does, with the spliced copy in place of a second, unmutated one."""
        callee_ir = _copy_ir(callee_ir)
        if self.validator is not None:
            self.validator(callee_ir)
        scope = block.scope
        instr = block.body[i]
        call_expr = instr.value
        callee_blocks = callee_ir.blocks

        # 1. relabel the callee's blocks past the caller's
        max_label = max(ir_utils._the_max_label.next(), max(caller_ir.blocks.keys()))
        callee_blocks = add_offset_to_labels(callee_blocks, max_label + 1)
        callee_blocks = simplify_CFG(callee_blocks)
        callee_ir.blocks = callee_blocks
        min_label = min(callee_blocks.keys())
        max_label = max(callee_blocks.keys())
        ir_utils._the_max_label.update(max_label)

        # 2. rename the callee's locals into new locals of the caller
        callee_scopes = icc._get_all_scopes(callee_blocks)
        assert len(callee_scopes) == 1
        callee_scope = callee_scopes[0]
        var_dict = {}
        for var in tuple(callee_scope.localvars._con.values()):
            if var.name not in callee_freevars:
                inlined_name = icc._created_inlined_var_name(
                    callee_ir.func_id.unique_name, var.name)
                new_var = scope.redefine(inlined_name, loc=var.loc)
                callee_scope.redefine(inlined_name, loc=var.loc)
                var_dict[var.name] = new_var
        replace_vars(callee_blocks, var_dict)

        # 3. the formal parameters become the call's arguments
        args = icc._get_callee_args(call_expr, callee_ir.func_id.func, block.body[i].loc,
                                    caller_ir)
        # 4. the type and call maps, where this worker keeps them
        if self._permit_update_type_and_call_maps:
            if arg_typs is None:
                raise TypeError("arg_typs should have a value not None")
            self.update_type_and_call_maps(callee_ir, arg_typs)
            callee_blocks = callee_ir.blocks
        icc._replace_args_with(callee_blocks, args)

        # 5. split the caller's block at the call
        new_blocks = []
        new_block = ir.Block(scope, block.loc)
        new_block.body = block.body[i + 1:]
        new_label = next_label()
        caller_ir.blocks[new_label] = new_block
        new_blocks.append((new_label, new_block))
        block.body = block.body[:i]
        block.body.append(ir.Jump(min_label, instr.loc))

        # 6. each return becomes an assignment to the call's target
        topo_order = find_topo_order(callee_blocks)
        icc._replace_returns(callee_blocks, instr.target, new_label)
        if (instr.target.name in caller_ir._definitions
                and call_expr in caller_ir._definitions[instr.target.name]):
            caller_ir._definitions[instr.target.name].remove(call_expr)

        # 7. insert the callee's blocks, with their definitions
        for label in topo_order:
            blk = callee_blocks[label]
            blk.scope = scope
            icc._add_definitions(caller_ir, blk)
            caller_ir.blocks[label] = blk
            new_blocks.append((label, blk))
        return callee_ir, callee_blocks, var_dict, new_blocks


@register_pass(mutates_CFG=True, analysis_only=False)
class InlineInlinables(_NumbaInlineInlinables):
    """Numba's ``inline_inlinables`` pass with :class:`InlineWorker`."""

    _name = "etnav_inline_inlinables"

    def run_pass(self, state):  # type: ignore[no-untyped-def]
        worker = InlineWorker(state.typingctx, state.targetctx, state.locals, state.pipeline,
                              state.flags, validator=icc.callee_ir_validator)
        modified = False
        work_list = list(state.func_ir.blocks.items())
        while work_list:
            _label, block = work_list.pop()
            for i, instr in enumerate(block.body):
                if isinstance(instr, ir.Assign):
                    expr = instr.value
                    if isinstance(expr, ir.Expr) and expr.op == "call":
                        if guard(self._do_work, state, work_list, block, i, expr, worker):
                            modified = True
                            break  # the block's structure changed
        if modified:
            # drop the unconditional jumps that the spliced-in blocks leave
            cfg = compute_cfg_from_blocks(state.func_ir.blocks)
            for dead in cfg.dead_nodes():
                del state.func_ir.blocks[dead]
            postproc.PostProcessor(state.func_ir).run()
            state.func_ir.blocks = simplify_CFG(state.func_ir.blocks)
        return True


def _swap(pm: PassManager) -> PassManager:
    out = PassManager(pm.pipeline_name)
    out.passes.extend((InlineInlinables if cls is _NumbaInlineInlinables else cls, desc)
                      for cls, desc in pm.passes)
    out.finalize()
    return out


def untyped_pipeline(state: Any, name: str = "untyped") -> PassManager:
    """Numba's untyped pipeline with :class:`InlineInlinables` (for callees' frontends)."""
    return _swap(DefaultPassBuilder.define_untyped_pipeline(state, name))


class Compiler(CompilerBase):
    """Numba's nopython pipeline with :class:`InlineInlinables`."""

    def define_pipelines(self) -> list[PassManager]:
        if self.state.flags.force_pyobject:  # pragma: no cover - the engines are nopython
            return [DefaultPassBuilder.define_objectmode_pipeline(self.state)]
        return [_swap(DefaultPassBuilder.define_nopython_pipeline(self.state))]


def pipeline_class() -> type[CompilerBase] | None:
    """:class:`Compiler` where this Numba is one of :data:`SUPPORTED`, else ``None``
    (Numba's default pipeline)."""
    return Compiler if SUPPORTED[0] <= _version() <= SUPPORTED[1] else None
