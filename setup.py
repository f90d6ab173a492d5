"""ament_python package ``dexgrip_ros``.

Installed by colcon (``colcon build --base-paths . interfaces``) for users
with a full ROS 2 Jazzy install, or by ``make setup`` into ``.venv`` with pip.
``setup.cfg`` sends the console scripts to ``lib/dexgrip_ros`` so that
``ros2 run dexgrip_ros <node>`` finds them; ``make setup`` puts copies there
too because pip ignores that option.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dexgrip_ros"

# Every ROS node of the package: console-script name -> module with main().
NODES = {
    "memory_node": "dexgrip_ros.memory_node",
    "sim_node": "dexgrip_ros.sim_node",
    "afferent_node": "dexgrip_ros.afferent_node",
    "estimator_node": "dexgrip_ros.estimator_node",
    "controller_node": "dexgrip_ros.controller_node",
    "recorder_node": "dexgrip_ros.recorder_node",
}

# Files installed under the prefix (the ament index marker, the manifest, the
# parameter files). ``tools/setup_env.py`` reads this list too: pip's editable
# installs skip data_files.
DATA_FILES = [
    ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
    (f"share/{PACKAGE}", ["package.xml"]),
    (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
    (f"share/{PACKAGE}/config/foxglove", sorted(glob("config/foxglove/*.json"))),
    (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
    # the committed estimator models, their metrics and test sets (dexgrip_ros.estimation)
    (f"share/{PACKAGE}/models", sorted(glob("models/*.pt") + glob("models/*.json")
                                      + glob("models/*.npz"))),
]

if __name__ == "__main__":  # setuptools and colcon both run this file as __main__
    setup(
        name=PACKAGE,
        version="0.1.0",
        packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
        data_files=DATA_FILES,
        install_requires=["setuptools"],
        zip_safe=True,
        maintainer="dexgrip developers",
        maintainer_email="dexgrip@example.com",
        description="Bio-inspired grasping of unknown objects as a ROS 2 node graph.",
        license="Apache-2.0",
        python_requires=">=3.11",
        entry_points={
            "console_scripts": [f"{name} = {module}:main" for name, module in NODES.items()]
            + ["dexgrip = dexgrip_ros.cli:main"],
        },
    )
