"""Where MjData keeps its contacts (wbmpc.sim.arena): offsets checked against the bindings."""

from __future__ import annotations

import ctypes

import mujoco

from wbmpc.sim.arena import contact_layout, data_address

BOX = """<mujoco><worldbody><geom type="plane" size="1 1 1"/>
<body pos="0 0 0.1"><freejoint/><geom type="box" size=".1 .1 .1"/></body></worldbody></mujoco>"""


def resting() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(BOX)
    d = mujoco.MjData(m)
    for _ in range(50):
        mujoco.mj_step(m, d)
    return m, d


def test_the_offsets_read_the_counts_and_the_arrays_the_bindings_show() -> None:
    m, d = resting()
    layout = contact_layout(d)
    assert layout is not None and d.ncon == 4 and d.nefc > 0
    for _ in range(3):  # the arena moves as the step allocates: read through the struct
        base = data_address(d)
        assert ctypes.c_int.from_address(base + layout.ncon).value == d.ncon
        assert ctypes.c_int.from_address(base + layout.nefc).value == d.nefc
        contact = ctypes.c_uint64.from_address(base + layout.contact).value
        assert contact == d.contact.dist.ctypes.data
        assert ctypes.c_uint64.from_address(base + layout.efc_force).value == (
            d.efc_force.ctypes.data
        )
        for c in range(d.ncon):
            at = contact + c * layout.stride
            pos = (ctypes.c_double * 3).from_address(at + layout.pos)
            geom = (ctypes.c_int * 2).from_address(at + layout.geom)
            row = ctypes.c_int.from_address(at + layout.efc_address).value
            assert list(pos) == list(d.contact.pos[c]) and list(geom) == list(d.contact.geom[c])
            assert row == d.contact.efc_address[c]
        mujoco.mj_step(m, d)


def test_data_without_contacts_gives_no_layout() -> None:
    m = mujoco.MjModel.from_xml_string(BOX)
    d = mujoco.MjData(m)  # the box above the floor: nothing to check the pointers on
    assert d.ncon == 0 and contact_layout(d) is None
