<!-- A small room, a few metres across: diffuse walls, a glass sphere, a mirror on the left wall, a diffuse ball, one point light. The atlas places it far from the origin (up to 1e7 and at UTM-like coordinates). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="6"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="72"/>
        <transform name="to_world">
            <lookat origin="0.9, 1.5, 0.1" target="-0.35, 0.7, -3" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
            <string name="component_format" value="float32"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="wall"><rgb name="reflectance" value="0.75, 0.72, 0.66"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.2, 0.55, 0.25"/></bsdf>
    <bsdf type="diffuse" id="floor_brown"><rgb name="reflectance" value="0.55, 0.45, 0.35"/></bsdf>

    <!-- The room: x in [-1.5, 1.5], y in [0, 2.5], z in [-4, 0.3] (metres). Rectangles
         ([-1,1]^2 at z = 0, normal +z) mapped by exact matrices; every normal faces inwards. -->
    <shape type="rectangle" id="left_wall">   <!-- x = -1.5, normal +x -->
        <transform name="to_world"><matrix value="0 0 1 -1.5   0 1.25 0 1.25   -2.15 0 0 -1.85   0 0 0 1"/></transform>
        <ref id="wall"/>
    </shape>
    <shape type="rectangle" id="right_wall">  <!-- x = +1.5, normal -x -->
        <transform name="to_world"><matrix value="0 0 -1 1.5   0 1.25 0 1.25   2.15 0 0 -1.85   0 0 0 1"/></transform>
        <ref id="green"/>
    </shape>
    <shape type="rectangle" id="floor">       <!-- y = 0, normal +y -->
        <transform name="to_world"><matrix value="1.5 0 0 0   0 0 1 0   0 -2.15 0 -1.85   0 0 0 1"/></transform>
        <ref id="floor_brown"/>
    </shape>
    <shape type="rectangle" id="ceiling">     <!-- y = 2.5, normal -y -->
        <transform name="to_world"><matrix value="1.5 0 0 0   0 0 -1 2.5   0 2.15 0 -1.85   0 0 0 1"/></transform>
        <ref id="wall"/>
    </shape>
    <shape type="rectangle" id="back_wall">   <!-- z = -4, normal +z -->
        <transform name="to_world"><matrix value="1.5 0 0 0   0 1.25 0 1.25   0 0 1 -4   0 0 0 1"/></transform>
        <ref id="wall"/>
    </shape>
    <shape type="rectangle" id="front_wall">  <!-- z = 0.3, normal -z, behind the camera -->
        <transform name="to_world"><matrix value="-1.5 0 0 0   0 1.25 0 1.25   0 0 -1 0.3   0 0 0 1"/></transform>
        <ref id="wall"/>
    </shape>

    <shape type="rectangle" id="mirror">      <!-- 5 cm in front of the left wall, facing +x -->
        <transform name="to_world"><matrix value="0 0 1 -1.45   0 0.6 0 1.3   -0.9 0 0 -2.4   0 0 0 1"/></transform>
        <bsdf type="conductor"><string name="material" value="none"/></bsdf>
    </shape>
    <shape type="sphere" id="glass_ball">
        <point name="center" x="0.45" y="0.45" z="-2.4"/>
        <float name="radius" value="0.45"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="-0.6" y="0.3" z="-3.3"/>
        <float name="radius" value="0.3"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.6, 0.15"/></bsdf>
    </shape>

    <emitter type="point">
        <point name="position" x="0.3" y="2.2" z="-1.6"/>
        <rgb name="intensity" value="3, 3, 3"/>
    </emitter>
</scene>
