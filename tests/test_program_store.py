"""The program store: a stored program gives the jit's values, and is found again without a
trace only under the same static key and array types."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ttpjax import _program_store
from ttpjax._dispatch import flat_jit

TRACES = []


@flat_jit
def model(x, scale, mode):
    TRACES.append((scale, mode))
    y = jnp.sin(x) * scale
    return {"y": y if mode == "plain" else jnp.cumsum(y), "total": jnp.sum(y)}


@pytest.fixture
def store(tmp_path, monkeypatch):
    """The store on in a fresh folder, taking this file's functions as it takes ttpjax's;
    this process's programs and the trace log cleared before and after."""
    monkeypatch.setattr(_program_store, "_CODE_IN_DIGEST", ("ttpjax.", __name__))
    _program_store._PROGRAMS.clear()
    TRACES.clear()
    _program_store.enable(tmp_path)
    yield tmp_path
    _program_store.enable(None)
    _program_store._PROGRAMS.clear()


def _files(path):
    return sorted(p.name for p in path.glob("*.ttpjax-program"))


def test_a_stored_program_is_read_back_without_a_trace_and_gives_the_same_values(store):
    x = jnp.linspace(0.0, 2.0, 7)
    first = model(x, 1.5, "plain")
    assert TRACES == [(1.5, "plain")] and len(_files(store)) == 1
    _program_store._PROGRAMS.clear()  # as a new process: only the file is left
    again = model(x + 1.0, 1.5, "plain")
    assert TRACES == [(1.5, "plain")]  # read, not traced
    expected = np.sin(np.asarray(x) + 1.0) * 1.5
    np.testing.assert_allclose(np.asarray(again["y"]), expected, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(float(again["total"]), expected.sum(), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(first["y"]), np.sin(np.asarray(x)) * 1.5,
                               rtol=1e-15, atol=1e-15)


def test_a_new_static_value_or_array_shape_is_a_new_program(store):
    x = jnp.linspace(0.0, 2.0, 7)
    model(x, 1.5, "plain")
    model(x, 2.5, "plain")
    model(x, 1.5, "cumulative")
    out = model(jnp.linspace(0.0, 2.0, 9), 1.5, "plain")
    assert len(TRACES) == 4 and len(_files(store)) == 4
    assert out["y"].shape == (9,)
    cum = model(x, 1.5, "cumulative")["y"]
    np.testing.assert_allclose(np.asarray(cum), np.cumsum(np.sin(np.asarray(x)) * 1.5),
                               rtol=1e-14)


@flat_jit
def apply(x, fn):
    return fn(x)


def test_a_static_value_without_a_faithful_text_is_not_stored(store, monkeypatch):
    monkeypatch.setattr(_program_store, "_CODE_IN_DIGEST", ("ttpjax.",))  # a user's code
    x = jnp.arange(3.0)
    np.testing.assert_array_equal(np.asarray(apply(x, lambda v: v * 2.0)), [0.0, 2.0, 4.0])
    np.testing.assert_array_equal(np.asarray(apply(x, lambda v: v * 3.0)), [0.0, 3.0, 6.0])
    assert _files(store) == []  # a function from outside the digested code: never on disk


def test_an_unreadable_file_is_replaced(store):
    x = jnp.linspace(0.0, 2.0, 7)
    model(x, 1.5, "plain")
    (path,) = store.glob("*.ttpjax-program")
    path.write_bytes(b"not a program")
    _program_store._PROGRAMS.clear()
    out = model(x, 1.5, "plain")
    assert len(TRACES) == 2
    np.testing.assert_allclose(np.asarray(out["y"]), np.sin(np.asarray(x)) * 1.5, rtol=1e-15)
    _program_store._PROGRAMS.clear()
    model(x, 1.5, "plain")
    assert len(TRACES) == 2  # the replacement is read


def test_a_call_inside_a_transformation_is_traced_in_line(store):
    import jax

    g = jax.grad(lambda s: model(jnp.ones(3), s, "plain")["total"])(jnp.asarray(2.0))
    np.testing.assert_allclose(float(g), 3 * np.sin(1.0), rtol=1e-15)
    assert _files(store) == []


def test_functions_of_ttpjax_are_written_by_name_code_and_closure():
    from ttpjax.design.constraints import _array_fn, _focal_fns

    text = _program_store._text
    assert text(_array_fn("imager.pixels_h")) == text(_array_fn("imager.pixels_h"))
    assert text(_array_fn("imager.pixels_h")) != text(_array_fn("imager.pixels_v"))
    assert "0x" not in text(_array_fn("imager.pixels_h"))
    # two lambdas of one line: one qualified name, two codes
    given, derived = (_focal_fns("imager.focal_length_cm", "imager.f_number", None, g)
                      for g in (True, False))
    assert given.__qualname__ == derived.__qualname__ and text(given) != text(derived)
    # a Module's repr shows an array field by its shape only: the text has every element
    a, b = Tagged(jnp.zeros(3), "x"), Tagged(jnp.asarray([0.0, 0.0, 1e-300]), "x")
    assert repr(a) == repr(b) and text(a) != text(b)
    with pytest.raises(_program_store._Unfaithful):
        text(lambda: 0)
    with pytest.raises(_program_store._Unfaithful):
        text(_Elided())


class _Elided:
    def __repr__(self):
        return "Table(0.0, 0.1, ..., 9.9)"



class Tagged(eqx.Module):
    value: jax.Array
    label: str = eqx.field(static=True)
    extra: jax.Array | None = None


@flat_jit
def doubled(tagged):
    TRACES.append(tagged.label)
    return Tagged(tagged.value * 2.0, tagged.label + "!")


def test_an_equinox_module_comes_back_with_its_static_fields(store):
    first = doubled(Tagged(jnp.arange(3.0), "a"))
    _program_store._PROGRAMS.clear()
    again = doubled(Tagged(jnp.ones(3), "a"))
    assert TRACES == ["a"] and len(_files(store)) == 1
    assert type(again) is Tagged and again.label == "a!" and again.extra is None
    np.testing.assert_array_equal(np.asarray(again.value), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(np.asarray(first.value), [0.0, 2.0, 4.0])


@flat_jit
def halved(x):
    TRACES.append("halved")
    return x * 0.5


def test_a_stored_programs_output_keys_the_next_call_alike_in_every_run(store):
    """The first run calls the next model on what a later run reads back (no weak types),
    so the later run finds the program the first one stored."""
    first = doubled(Tagged(halved(1.0), "w"))
    assert len(_files(store)) == 2
    _program_store._PROGRAMS.clear()
    TRACES.clear()
    again = doubled(Tagged(halved(1.0), "w"))
    assert TRACES == [] and len(_files(store)) == 2
    assert float(again.value) == float(first.value) == 1.0


@pytest.mark.slow
def test_a_sweep_reads_its_stored_program_and_gives_the_jit_values(store):
    from ttpjax.scenarios import load_config
    from ttpjax.sweep import compile_sweep

    config = load_config("report-4.5")
    theta = np.array([[2.0], [10.0]])
    kw = dict(ranges_km=[1.0, 3.0], chunk_size=2, probabilities=(0.5,))
    stored = compile_sweep(config, ["imager.display.luminance_fL"], **kw)
    assert stored.traces == 1 and len(_files(store)) == 1
    _program_store._PROGRAMS.clear()
    again = compile_sweep(config, ["imager.display.luminance_fL"], **kw)
    assert again.traces == 0  # read from the store
    _program_store.enable(None)
    plain = compile_sweep(config, ["imager.display.luminance_fL"], **kw)
    want, got = plain.run(theta), again.run(theta)
    assert set(got) == set(want)
    for k in want:
        np.testing.assert_array_equal(got[k], want[k])


def test_programs_compiled_with_compiler_options_give_the_same_values(store):
    """The command line's XLA options change how a program is compiled, not its values."""
    from ttpjax._compile_cache import FAST_COMPILE_OPTIONS

    x = jnp.linspace(0.0, 2.0, 7)
    plain = model(x, 1.5, "cumulative")
    _program_store._PROGRAMS.clear()
    _program_store.enable(store, {**FAST_COMPILE_OPTIONS, "xla_cpu_no_such_option": True})
    fast = model(x, 1.5, "cumulative")
    np.testing.assert_array_equal(np.asarray(fast["y"]), np.asarray(plain["y"]))
    np.testing.assert_allclose(np.asarray(fast["y"]), np.cumsum(np.sin(np.asarray(x)) * 1.5),
                               rtol=1e-14)


def test_only_the_compiler_options_this_jaxlib_accepts_are_kept():
    from ttpjax._compile_cache import FAST_COMPILE_OPTIONS, SWEEP_COMPILE_OPTIONS

    assert _program_store.accepted_options({"xla_cpu_no_such_option": True}) == {}
    for options in (FAST_COMPILE_OPTIONS, SWEEP_COMPILE_OPTIONS):
        assert _program_store.accepted_options(options).items() <= options.items()


def test_a_throughput_program_is_compiled_with_the_throughput_options(store, monkeypatch):
    """A program that runs many times (a sweep's) gets :func:`enable`'s throughput options,
    every other program its compiler options."""
    from ttpjax._compile_cache import FAST_COMPILE_OPTIONS, SWEEP_COMPILE_OPTIONS

    used = []
    compile_lowered = jax.stages.Lowered.compile

    def compile_and_record(self, compiler_options=None):
        used.append(compiler_options)
        return compile_lowered(self, compiler_options=compiler_options)

    _program_store.enable(store, FAST_COMPILE_OPTIONS, SWEEP_COMPILE_OPTIONS)
    want = {kind: _program_store.accepted_options(options) or None
            for kind, options in (("fast", FAST_COMPILE_OPTIONS),
                                  ("sweep", SWEEP_COMPILE_OPTIONS))}
    assert want["fast"] != want["sweep"] or want["fast"] is None
    monkeypatch.setattr(jax.stages.Lowered, "compile", compile_and_record)

    def flat(_, arrays):
        return {"y": jnp.cos(arrays[0]) * 2.0}

    x = jnp.linspace(0.0, 1.0, 5)
    for throughput in (False, True):
        used.clear()
        out = _program_store.program(model, flat, ("cos", throughput), [x],
                                     throughput=throughput)([x])
        np.testing.assert_allclose(np.asarray(out["y"]), 2.0 * np.cos(np.asarray(x)),
                                   rtol=1e-15)
        assert used[-1] == want["sweep" if throughput else "fast"]
