"""Each driver's commands are rows of its twin's table (a rename on either side fails here).

Every declared setting of the scope and invented-DAQ drivers is read, written back with the
value read and read again, with no SCPI error queued; the generator's are in
``tests/simulators/test_twin_33522b.py``.
"""

import pytest

from instruments import Acquisition, InfiniiVisionScope
from simulators import open_rig


@pytest.mark.parametrize(("driver", "role"), [(InfiniiVisionScope, "scope"),
                                              (Acquisition, "acquisition")])
def test_every_setting_is_in_the_twins_table(driver, role):
    with open_rig("empty", noise=False) as rig, \
            driver(rig.resource_manager, rig.addresses[role]) as inst:
        owners = [inst, *inst._all_channels()]
        seen = 0
        for owner in owners:
            for name, setting in owner.settings().items():
                if setting.get_cmd is None or setting.set_cmd is None:
                    continue
                value = getattr(owner, name)
                setattr(owner, name, value)
                assert getattr(owner, name) == value, name
                inst.check_errors()
                seen += 1
        assert seen >= (8 + 4 * 7 if role == "scope" else 3 + 6 * 2)
        # and the driver's whole record cycle speaks the table too
        inst.acquire()
        inst.check_errors()
