"""Parameters: the paper's data in config/case_study.yaml, aliases, and one-line errors."""

from pathlib import Path

import pytest

from amb_plant import Config, ParameterError

CASE = Path(__file__).resolve().parent.parent / "config" / "case_study.yaml"

# the case study as printed in the paper (section "A case study"), in SI units
PAPER = {"m_r": 20, "R_r": 44.5e-3, "e": 0.2e-3, "phi": 0, "m_b": 0.1, "R_b": 45.0e-3, "l_b": 10.0e-3,
         "c_b": 1e4, "k_b": 2e8, "E_r": 2.1e11, "E_b": 2.1e11, "nu_r": 0.3, "nu_b": 0.3, "K_r": 35, "K_b": 35,
         "kappa_r": 8.9e-6, "kappa_b": 8.9e-6, "c_r": 0.5e-3, "c_m": 0.8e-3, "mu": 0.1, "Omega": 1000,
         "x_r0": -0.5e-3, "y_r0": 0.0, "V": 0.2}


def test_case_study_file_holds_the_paper_data():
    cfg = Config.load(CASE)
    for symbol, value in PAPER.items():
        assert cfg[symbol] == pytest.approx(value, rel=1e-12), symbol


def test_overrides_accept_paper_symbols_and_keys():
    cfg = Config.load(CASE, ["beta=-135", "bearing.stiffness=3e8", "mu=0.3"])
    assert (cfg["initial.beta_deg"], cfg["k_b"], cfg["bearing.friction"]) == (-135.0, 3e8, 0.3)


@pytest.mark.parametrize("item, words", [
    ("m_r=-1", ["rotor.mass", "m_r", "-1", "(0, 100000] kg"]),
    ("mu=nan", ["bearing.friction", "nan"]),
    ("controller.delay_samples=2", ["controller.delay_samples", "2", "[0, 1]"]),
    ("shock.kind=hammer", ["shock.kind", "hammer", "none, velocity, pulse"]),
    ("c_r=0.9e-3", ["c_r", "0.0009", "c_m"]),
    ("x_r0=0.9e-3", ["x_r0", "0.0009", "c_m"]),
    ("nonsense=1", ["nonsense"]),
    ("m_r", ["key=value"]),
])
def test_bad_values_name_the_key_value_and_range(item, words):
    with pytest.raises(ParameterError) as err:
        Config.load(CASE, [item])
    text = str(err.value)
    assert "\n" not in text
    for w in words:
        assert w in text


def test_missing_config_file_is_a_clear_error(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        Config.load(tmp_path / "nope.yaml")


@pytest.mark.parametrize("item, key", [("m_r=true", "rotor.mass"), ("controller.delay_samples=false", "delay_samples"),
                                       ("m_r=yes", "rotor.mass")])
def test_booleans_are_not_numbers(item, key):
    # Python counts True as 1: without the check m_r=true ran with a 1 kg rotor
    with pytest.raises(ParameterError, match=f"{key}.*True|{key}.*False"):
        Config.load(CASE, [item])
    assert Config.load(CASE, ["controller.harmonic=true"])["controller.harmonic"] is True


@pytest.mark.parametrize("content", [b"rotor: {mass: [1,\n", b"rotor:\n  mass: 1\n mass: 2\n",
                                     b"\x7fELF\x02\x01\xd0\xff\x00"])
def test_malformed_or_binary_yaml_is_one_line_naming_the_file(tmp_path, content):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ParameterError) as err:
        Config.load(path)
    text = str(err.value)
    assert "\n" not in text and str(path) in text and "YAML" in text


def test_malformed_set_value_is_one_line():
    with pytest.raises(ParameterError, match=r"--set 'k_b=\['.*YAML"):
        Config.load(CASE, ["k_b=["])


def test_window_longer_than_the_run_is_clamped_with_a_note():
    cfg = Config.load(CASE, ["sim.duration=0.05"])
    assert cfg["sim.window"] == 0.05
    assert len(cfg.notes) == 1 and "sim.window" in cfg.notes[0] and "0.05" in cfg.notes[0]
    longer = cfg.with_values({"sim.duration": 1.0})  # the asked window comes back once it fits
    assert longer["sim.window"] == 0.1 and longer.notes == ()
    assert Config.load(CASE).notes == ()


def test_set_values_are_read_for_their_setting():
    """--set controller.law=off names the law (YAML alone would read a boolean), and 1e-13 is a number
    (YAML 1.1 reads it as text); a YAML file's unquoted off gets a hint."""
    from amb_plant.params import Config, ParameterError

    assert Config.load(None, ["controller.law=off"])["controller.law"] == "off"
    with pytest.raises(ParameterError, match=r"sensor.quantum = 1e-13 is out of range"):
        Config.load(None, ["sensor.quantum=1e-13"])
    with pytest.raises(ParameterError, match="quote the word"):
        Config({"controller.law": False})
