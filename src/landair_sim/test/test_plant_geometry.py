"""The model's geometry (landair_model.geometry) against the plant that integrates it: the contact
height at which the tires first touch and the static ride height at rest."""
import numpy as np
import pytest

from landair_model import geometry as g
from landair_model.params import PlantParams, load_plant_params
from landair_model.terrain import Terrain
from landair_sim.plant import Plant

P = PlantParams()
UNFOLDED = np.zeros(4)
FOLDED = np.array(P.folded_angles)


def test_the_tires_touch_at_the_contact_height():
    for arms in ('unfolded', 'folded'):
        angles = UNFOLDED if arms == 'unfolded' else FOLDED
        h = g.contact_height(P, angles)
        # the plant: 1 mm higher no tire touches, 1 mm lower all four push
        plant = Plant(P, Terrain())
        assert not plant.reset(position=(0.0, 0.0, h + 1e-3), on_ground=False,
                               arms=arms).wheel_contact.any()
        low = plant.reset(position=(0.0, 0.0, h - 1e-3), on_ground=False, arms=arms)
        assert low.wheel_contact.all()
        assert low.tire_normal_force == pytest.approx([P.tires.vertical_stiffness * 1e-3] * 4)


@pytest.mark.parametrize('over,arms,tol', [({}, 'unfolded', 1e-12), ({}, 'folded', 2e-6),
                                           ({'body.total_mass': 30.0}, 'folded', 2e-6),
                                           ({'chassis.wheel_x_front': 0.22,
                                             'chassis.wheel_x_rear': -0.34}, 'unfolded', 3e-4)])
def test_static_ride_height_matches_the_plant_at_rest(over, arms, tol):
    params = load_plant_params(overrides=over)
    angles = UNFOLDED if arms == 'unfolded' else FOLDED
    rest = Plant(params, Terrain()).reset(arms=arms)
    height = g.static_ride_height(params, angles)
    assert height == pytest.approx(rest.height_above_ground, abs=tol)
