<!-- A Mitsuba 0.6 file, read through the upgrade of files older than 2.0.0: camelCase names (toWorld, maxDepth, sampleCount, fovAxis, componentFormat, intIOR/extIOR, specularReflectance, cutoffAngle/beamWidth, wrapMode), a diffuse BSDF's diffuseReflectance (as a colour and as a texture), a plastic's diffuseReflectance (not renamed), uoffset/voffset/uscale/vscale on a checkerboard and a bitmap; point and spot lights, a dielectric and a conductor. -->
<scene version="0.6.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="depth" value="6"/>

    <integrator type="whitted">
        <integer name="maxDepth" value="$depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="42"/>
        <string name="fovAxis" value="y"/>
        <transform name="toWorld">
            <lookat origin="0, 1.5, 5" target="0, 0.9, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sampleCount" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <string name="componentFormat" value="float32"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="point">
        <point name="position" x="1.2" y="2.7" z="2.2"/>
        <rgb name="intensity" value="9, 8.5, 8"/>
    </emitter>
    <emitter type="spot">
        <transform name="toWorld">
            <lookat origin="-1.4, 2.8, 1" target="-0.8, 0, -0.3" up="0, 1, 0"/>
        </transform>
        <float name="cutoffAngle" value="28"/>
        <float name="beamWidth" value="18"/>
        <rgb name="intensity" value="14, 11, 7"/>
    </emitter>

    <!-- Floor: a checkerboard moved by uoffset then scaled (to_uv = scale · translate). -->
    <shape type="rectangle">
        <transform name="toWorld"><scale value="2.5"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="diffuseReflectance">
                <rgb name="color0" value="0.75, 0.72, 0.65"/>
                <rgb name="color1" value="0.2, 0.25, 0.35"/>
                <float name="uoffset" value="0.1"/>
                <float name="uscale" value="4"/>
                <integer name="vscale" value="3"/>
            </texture>
        </bsdf>
    </shape>
    <!-- Back wall: a bitmap with voffset and both scales. -->
    <texture type="bitmap" id="tiles">
        <string name="filename" value="textures/tiles.png"/>
        <string name="wrapMode" value="repeat"/>
        <float name="voffset" value="0.3"/>
        <float name="uscale" value="1.5"/>
        <float name="vscale" value="0.75"/>
    </texture>
    <shape type="rectangle">
        <transform name="toWorld"><scale x="2.5" y="1.6"/><translate y="1.6" z="-2"/></transform>
        <bsdf type="diffuse"><ref name="diffuseReflectance" id="tiles"/></bsdf>
    </shape>
    <!-- Side walls, plain colours given as diffuseReflectance. -->
    <shape type="rectangle">
        <transform name="toWorld"><scale x="2" y="1.6"/><rotate y="1" angle="90"/><translate x="-2.5" y="1.6"/></transform>
        <bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.6, 0.25, 0.2"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="toWorld"><scale x="2" y="1.6"/><rotate y="1" angle="-90"/><translate x="2.5" y="1.6"/></transform>
        <bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.25, 0.5, 0.3"/></bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="-0.9" y="0.55" z="0.2"/>
        <float name="radius" value="0.55"/>
        <bsdf type="dielectric">
            <float name="intIOR" value="1.5"/>
            <string name="extIOR" value="air"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="material-Au-sphere">
        <point name="center" x="0.55" y="0.5" z="-0.6"/>
        <float name="radius" value="0.5"/>
        <bsdf type="conductor">
            <string name="material" value="Au"/>
            <rgb name="specularReflectance" value="0.9, 0.9, 0.9"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.3" y="0.35" z="0.7"/>
        <float name="radius" value="0.35"/>
        <bsdf type="plastic">
            <rgb name="diffuseReflectance" value="0.15, 0.3, 0.7"/>
            <float name="intIOR" value="1.6"/>
        </bsdf>
    </shape>
</scene>
