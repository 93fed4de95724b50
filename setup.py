"""ament_python package: also installable with pip (see README)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'assembly_assist'
NODES = {
    'infer_node': 'infer_node',
    'fetch_planner_node': 'fetch_planner_node',
    'sim_arm_node': 'sim_arm_node',
    'assist_bringup': 'bringup',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/tasks', glob('config/tasks/*.yaml')),
        ('share/' + PACKAGE + '/models', glob('models/*')),
        ('share/' + PACKAGE + '/data/shelf_game', glob('data/shelf_game/*')),
        ('share/' + PACKAGE + '/data/bookcase', glob('data/bookcase/*')),
        ('share/' + PACKAGE + '/data/sessions', ['data/sessions/README.md']),
        ('share/' + PACKAGE + '/data/sessions/shelf_game_13433',
         glob('data/sessions/shelf_game_13433/*')),
        # 'ros2 run' looks for executables in <prefix>/lib/<package>/; with pip the console
        # scripts land in <prefix>/bin, so small launchers are installed there too.
        ('lib/' + PACKAGE, sorted(glob('launchers/*'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='assembly_assist developers',
    description='Two-stage clustering of human preferences for proactive part fetching.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': ['assembly_assist = assembly_assist.cli.main:main']
        + [f'{exe} = {PACKAGE}.ros.{module}:main' for exe, module in NODES.items()],
    },
)
