# rosdep keys that ros/rosdistro does not have (yet), installed from PyPI. Register once, then rosdep resolves them:
#   echo "yaml file://$PWD/ros2_ws/rosdep/socbots.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-socbots.list
#   rosdep update && rosdep install --from-paths ros2_ws/src --ignore-src -y
# Keys follow the rosdistro convention for pip-only packages (python3-<name>-pip).
python3-pymunk-pip:
  debian:
    pip:
      packages: [pymunk]
  fedora:
    pip:
      packages: [pymunk]
  osx:
    pip:
      packages: [pymunk]
  ubuntu:
    pip:
      packages: [pymunk]
python3-imageio-ffmpeg-pip:
  debian:
    pip:
      packages: [imageio-ffmpeg]
  fedora:
    pip:
      packages: [imageio-ffmpeg]
  osx:
    pip:
      packages: [imageio-ffmpeg]
  ubuntu:
    pip:
      packages: [imageio-ffmpeg]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  osx:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  fedora:
    pip:
      packages: [mcap-ros2-support]
  osx:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  fedora:
    pip:
      packages: [foxglove-sdk]
  osx:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-ray-pip:
  debian:
    pip:
      packages: [ray]
  fedora:
    pip:
      packages: [ray]
  osx:
    pip:
      packages: [ray]
  ubuntu:
    pip:
      packages: [ray]
python3-jsonschema-rs-pip:
  debian:
    pip:
      packages: [jsonschema-rs]
  fedora:
    pip:
      packages: [jsonschema-rs]
  osx:
    pip:
      packages: [jsonschema-rs]
  ubuntu:
    pip:
      packages: [jsonschema-rs]
