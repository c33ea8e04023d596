"""experiments.thesis_tables: the transcribed numbers agree with each other and with eq. 7.1."""

from __future__ import annotations

import pytest

from experiments import thesis_tables as tt


def test_table_7_1_rows_as_printed():
    assert [(r.speed_m_s, r.angular_velocity_deg_s, r.roll_deg) for r in tt.TABLE_7_1] == [
        (8, 87, 51.1), (9, 96, 57.0), (10, 114, 63.8), (11, 121, 67.1),
        (12, 136, 71.0), (13, 145, 73.4), (14, 153, 75.3), (15, 168, 77.4),
    ]


@pytest.mark.parametrize("row", tt.TABLE_7_1, ids=lambda r: f"{r.speed_m_s}m/s")
def test_table_7_1_roll_follows_eq_7_1(row):
    # the printed roll is eq. 7.1 (g = 9.81) rounded to 0.1 deg
    assert tt.roll_from_turn_rate_deg(row.speed_m_s, row.angular_velocity_deg_s) == pytest.approx(row.roll_deg, abs=0.06)
    back = tt.turn_rate_from_roll_deg_s(row.speed_m_s, tt.roll_from_turn_rate_deg(row.speed_m_s, row.angular_velocity_deg_s))
    assert back == pytest.approx(row.angular_velocity_deg_s, rel=1e-12)


def test_table_7_1_angular_velocity_grows_with_speed():
    w = [r.angular_velocity_deg_s for r in tt.TABLE_7_1]
    assert all(b > a for a, b in zip(w, w[1:]))
    assert tt.SECTION_7_2["chosen_max_angular_velocity_deg_s"] == tt.TABLE_7_1[-1].angular_velocity_deg_s


def test_table_7_2_as_printed():
    assert [(r.rms_x_m, r.rms_y_m) for r in tt.TABLE_7_2] == [(0.0165, 0.0013), (0.0163, 0.0016), (0.5993, 0.0009)]


@pytest.mark.parametrize("table", [tt.TABLE_8_1, tt.TABLE_8_2, tt.TABLE_8_3])
def test_chapter_8_rates_are_whole_scenarios_of_50(table):
    n = tt.CHAPTER_8_SETUP["n_scenarios"]
    for row in table:
        for rate in (row.failure_rate, row.close_call_rate):
            assert rate * n == pytest.approx(round(rate * n), abs=1e-9)
        assert row.fitness == int(row.fitness)


def test_chapter_8_tables_agree_with_the_text():
    runs = tt.CHAPTER_8_RUNS
    assert tt.TABLE_8_1[-1].fitness == runs["two_radars"]["best_fitness"] == 746
    assert tt.TABLE_8_1[-1].orientation_deg == runs["two_radars"]["optimum_deg"] == 34.6
    assert tt.TABLE_8_2[-1].fitness == runs["two_lasers"]["best_fitness"] == 348
    assert tt.TABLE_8_2[-1].orientation_deg == runs["two_lasers"]["optimum_deg"] == 25.1
    assert tt.TABLE_8_3[-1].fitness == runs["two_lasers_one_radar"]["best_fitness"] == 304
    # the single forward radar is the same baseline in Tables 8.1 and 8.3
    assert (tt.TABLE_8_1[0].fitness, tt.TABLE_8_1[0].failure_rate, tt.TABLE_8_1[0].close_call_rate) == (
        tt.TABLE_8_3[0].fitness, tt.TABLE_8_3[0].failure_rate, tt.TABLE_8_3[0].close_call_rate)
    # "the optimal solution results in only one failure" (8.4): 1 of 50
    assert tt.TABLE_8_3[-1].failure_rate == 1 / 50
    assert tt.TABLE_8_2[-1].failure_rate == 0.0


def test_table_4_2_and_setups():
    radar = {s.name: s for s in tt.TABLE_4_2}["RADAR"]
    assert (radar.range_m, radar.fov_h_deg, radar.accuracy_m, radar.max_rate_hz) == (120, 50, 0.22, 90)
    assert tt.SECTION_7_2["radar_range_m"] == radar.range_m
    assert tt.SECTION_7_4["safety_radius_m"] == 4.0 and tt.SECTION_7_2["safety_radius_m"] == 2.0
    # eq. 4.14: G = 1 - (1 - acc)^(1/n) with acc = 0.99, n = 20 is the 0.2057 of section 7.5
    assert 1 - (1 - 0.99) ** (1 / 20) == pytest.approx(tt.SECTION_7_5["dimension_filter_gain"], abs=5e-5)
    assert set(tt.TABLES) == {"4.2", "7.1", "7.2", "8.1", "8.2", "8.3"}
